#include <marion/render/SphereRuns.h>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace marion {
namespace {

struct Ball {
    glm::dvec3 centre{0.0};
    double radius = 0.0;
};

// The smallest ball holding both `a` and `b`.
Ball enclosing(const Ball& a, const Ball& b) {
    const double d = glm::distance(a.centre, b.centre);
    if (d + b.radius <= a.radius) {
        return a;
    }
    if (d + a.radius <= b.radius) {
        return b;
    }
    const double radius = 0.5 * (d + a.radius + b.radius);
    // d > 0 here: with d = 0 one ball holds the other.
    return {a.centre + (b.centre - a.centre) * ((radius - a.radius) / d), radius};
}

// `v` rounded to float precision. Each component goes through a float
// variable of its own: GCC 12 at -O2 vectorised the round trip of a whole
// glm::dvec3(glm::vec3(v)) into nothing here, which left the bounds a
// rounding short of the points they should hold (SphereRunsTest).
glm::dvec3 floatPrecision(const glm::dvec3& v) {
    const volatile float x = static_cast<float>(v.x);
    const volatile float y = static_cast<float>(v.y);
    const volatile float z = static_cast<float>(v.z);
    return {x, y, z};
}

// A radius of float precision at least `r`, with a float's step to spare
// for the rounding of the double arithmetic that gave `r`.
double roundedUp(double r) {
    return static_cast<double>(
        std::nextafter(static_cast<float>(r), std::numeric_limits<float>::infinity()));
}

// A ball of float precision holding points [first, first + count) of
// `points`: centred on their box, reaching the farthest one.
Ball boundOf(const PagedArray<glm::vec3>& points, std::size_t first, std::size_t count) {
    glm::dvec3 low(points[first]);
    glm::dvec3 high = low;
    for (std::size_t i = first + 1; i < first + count; ++i) {
        low = glm::min(low, glm::dvec3(points[i]));
        high = glm::max(high, glm::dvec3(points[i]));
    }
    const glm::dvec3 centre = floatPrecision(0.5 * (low + high));
    double radius = 0.0;
    for (std::size_t i = first; i < first + count; ++i) {
        radius = std::max(radius, glm::distance(centre, glm::dvec3(points[i])));
    }
    return {centre, roundedUp(radius)};
}

// A ball of float precision holding both `a` and `b`. Children's balls are
// of float precision too, so the stored bounds nest exactly.
Ball boundOf(const Ball& a, const Ball& b) {
    const glm::dvec3 centre = floatPrecision(enclosing(a, b).centre);
    const double radius = std::max(glm::distance(centre, a.centre) + a.radius,
                                   glm::distance(centre, b.centre) + b.radius);
    return {centre, roundedUp(radius)};
}

glm::vec4 stored(const Ball& ball) {
    return {glm::vec3(ball.centre), static_cast<float>(ball.radius)};
}

// The ball of a run's bound: exact, the bound being a ball of float precision.
Ball ballOf(const SphereRun& run) {
    return {glm::dvec3(glm::vec3(run.bound)), static_cast<double>(run.bound.w)};
}

void addFibre(const FibreSet& fibres, const FibreRange& range, std::vector<SphereRun>& runs) {
    const PagedArray<glm::vec3>& points = fibres.points();
    const std::size_t n = range.count;
    if (n == 0) {
        return;
    }
    double longest = 0.0;
    for (std::size_t i = range.first + 1; i < range.first + n; ++i) {
        longest =
            std::max(longest, glm::distance(glm::dvec3(points[i]), glm::dvec3(points[i - 1])));
    }
    SphereRun fibreRun;
    fibreRun.fibre =
        range.id == std::numeric_limits<std::uint32_t>::max() ? range.id : range.id + 1;
    fibreRun.longestSegment = static_cast<float>(longest);

    // Level 0: SPHERES_PER_RUN consecutive vertices each.
    std::size_t levelStart = runs.size();
    for (std::size_t start = 0; start < n; start += SPHERES_PER_RUN) {
        const std::size_t count = std::min<std::size_t>(SPHERES_PER_RUN, n - start);
        const std::size_t first = range.first + start;
        SphereRun run = fibreRun;
        run.bound = stored(boundOf(points, first, count));
        run.first = static_cast<std::uint32_t>(first);
        run.count = static_cast<std::uint32_t>(count);
        if (fibres.hasRadii()) {
            run.minRadius = std::numeric_limits<float>::max();
            for (std::size_t i = first; i < first + count; ++i) {
                run.minRadius = std::min(run.minRadius, fibres.radii()[i]);
            }
        }
        runs.push_back(run);
    }

    // Level L + 1 from pairs of level L, until one run holds the fibre.
    for (std::uint32_t level = 1; runs.size() - levelStart > 1; ++level) {
        const std::size_t childStart = levelStart;
        const std::size_t childEnd = runs.size();
        levelStart = childEnd;
        const std::size_t stride = std::size_t{1} << level;
        const std::size_t span = std::size_t{SPHERES_PER_RUN} << level;
        for (std::size_t c = childStart; c < childEnd; c += 2) {
            const std::size_t start = ((c - childStart) / 2) * span;
            SphereRun run = fibreRun;
            run.bound = runs[c].bound;
            run.minRadius = runs[c].minRadius;
            runs[c].parent = static_cast<std::uint32_t>(runs.size());
            if (c + 1 < childEnd) {
                run.bound = stored(boundOf(ballOf(runs[c]), ballOf(runs[c + 1])));
                run.minRadius = std::min(run.minRadius, runs[c + 1].minRadius);
                runs[c + 1].parent = static_cast<std::uint32_t>(runs.size());
            }
            run.first = static_cast<std::uint32_t>(range.first + start);
            run.count = static_cast<std::uint32_t>(
                std::min<std::size_t>(SPHERES_PER_RUN, (n - start + stride - 1) / stride));
            const std::size_t last = n - 1; // within the fibre
            if (last < start + span && (last - start) % stride != 0) {
                run.endOffset = static_cast<std::uint32_t>(last - start);
            }
            run.level = level;
            runs.push_back(run);
        }
    }
}

} // namespace

std::vector<SphereRun> buildSphereRuns(const FibreSet& fibres) {
    std::vector<SphereRun> runs;
    // About two runs per SPHERES_PER_RUN vertices, plus a fibre's top levels.
    runs.reserve(2 * fibres.vertexCount() / SPHERES_PER_RUN + 2 * fibres.fibreCount());
    for (const FibreRange& range : fibres.fibres()) {
        addFibre(fibres, range, runs);
    }
    return runs;
}

} // namespace marion
