#include <marion/core/Error.h>
#include <marion/processing/FibreProcessing.h>

#include <glm/geometric.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace marion {
namespace {

// Cumulative arc length at every point.
std::vector<double> arcLengths(const std::vector<glm::vec3>& points) {
    std::vector<double> s(points.size(), 0.0);
    for (std::size_t i = 1; i < points.size(); ++i) {
        s[i] = s[i - 1] + glm::length(glm::dvec3(points[i]) - glm::dvec3(points[i - 1]));
    }
    return s;
}

bool isClosed(const std::vector<glm::vec3>& points) {
    return points.size() >= 4 && points.front() == points.back();
}

} // namespace

FibreSet transformFibres(const FibreSet& fibres, glm::vec3 scale, glm::vec3 offset) {
    FibreSet out;
    const float radiusScale = (std::abs(scale.x) + std::abs(scale.y) + std::abs(scale.z)) / 3.0f;
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        std::vector<glm::vec3> points = fibres.fibrePoints(f);
        for (glm::vec3& p : points) {
            p = offset + p * scale;
        }
        std::vector<float> radii = fibres.fibreRadii(f);
        for (float& r : radii) {
            r *= radiusScale;
        }
        out.addFibre(fibres.fibres()[f].id, points, radii);
    }
    return out;
}

FibreSet removeShortFibres(const FibreSet& fibres, float minLengthUm) {
    FibreSet out;
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        if (fibres.length(f) >= static_cast<double>(minLengthUm) && fibres.fibres()[f].count > 0) {
            out.addFibre(fibres.fibres()[f].id, fibres.fibrePoints(f), fibres.fibreRadii(f));
        }
    }
    return out;
}

FibreSet resampleFibres(const FibreSet& fibres, float spacingUm) {
    if (!(spacingUm > 0.0f) || !std::isfinite(spacingUm)) {
        throw DataError("fibre spacing must be a positive number of µm, not " +
                        std::to_string(spacingUm));
    }
    FibreSet out;
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        const std::vector<glm::vec3> points = fibres.fibrePoints(f);
        const std::vector<float> radii = fibres.fibreRadii(f);
        const std::uint32_t id = fibres.fibres()[f].id;
        if (points.empty()) {
            continue;
        }
        const std::vector<double> s = arcLengths(points);
        const double length = s.back();
        if (length <= 0.0) {
            const float r = radii.empty() ? 0.0f : radii.front();
            out.addFibre(id, std::span<const glm::vec3>(points.data(), 1),
                         radii.empty() ? std::span<const float>() : std::span<const float>(&r, 1));
            continue;
        }
        const auto steps = static_cast<std::size_t>(
            std::max(1.0, std::ceil(length / static_cast<double>(spacingUm))));
        std::vector<glm::vec3> sampled;
        std::vector<float> sampledRadii;
        sampled.reserve(steps + 1);
        std::size_t segment = 1;
        for (std::size_t k = 0; k <= steps; ++k) {
            const double target = length * static_cast<double>(k) / static_cast<double>(steps);
            while (segment + 1 < points.size() && s[segment] < target) {
                ++segment;
            }
            const double span = s[segment] - s[segment - 1];
            const double t =
                span > 0.0 ? std::clamp((target - s[segment - 1]) / span, 0.0, 1.0) : 1.0;
            const glm::dvec3 a(points[segment - 1]);
            const glm::dvec3 b(points[segment]);
            sampled.push_back(k == steps ? points.back() : glm::vec3(a + (b - a) * t));
            if (!radii.empty()) {
                sampledRadii.push_back(static_cast<float>(
                    static_cast<double>(radii[segment - 1]) +
                    static_cast<double>(radii[segment] - radii[segment - 1]) * t));
            }
        }
        sampled.front() = points.front();
        out.addFibre(id, sampled, sampledRadii);
    }
    return out;
}

FibreSet smoothFibres(const FibreSet& fibres, float sigmaUm) {
    if (!(sigmaUm >= 0.0f) || !std::isfinite(sigmaUm)) {
        throw DataError("fibre smoothing sigma must be a non-negative number of µm, not " +
                        std::to_string(sigmaUm));
    }
    if (sigmaUm == 0.0f) {
        return fibres;
    }
    const auto sigma = static_cast<double>(sigmaUm);
    const double window = 3.0 * sigma;
    FibreSet out;
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        const std::vector<glm::vec3> points = fibres.fibrePoints(f);
        const std::vector<float> radii = fibres.fibreRadii(f);
        const std::uint32_t id = fibres.fibres()[f].id;
        if (points.size() < 3) {
            out.addFibre(id, points, radii);
            continue;
        }
        const std::vector<double> s = arcLengths(points);
        const double length = s.back();
        const bool closed = isClosed(points);
        const std::size_t n = points.size();

        // The curve as a function of arc length, extended past the ends: by
        // point reflection about the endpoint for open fibres
        // (p(-u) = 2 p(0) - p(u)), periodically for closed ones.
        struct Sample {
            double s;
            glm::dvec3 p;
            double r;
        };
        std::vector<Sample> extended;
        extended.reserve(3 * n);
        const auto radius = [&](std::size_t i) {
            return radii.empty() ? 0.0 : static_cast<double>(radii[i]);
        };
        for (std::size_t i = 1; i < n && !closed && s[i] <= window; ++i) { // before the start
            extended.push_back({-s[i], 2.0 * glm::dvec3(points.front()) - glm::dvec3(points[i]),
                                2.0 * radius(0) - radius(i)});
        }
        if (closed) { // periodic: the samples before the start are the tail's
            for (std::size_t i = 0; i + 1 < n; ++i) {
                if (length - s[i] <= window) {
                    extended.push_back({s[i] - length, glm::dvec3(points[i]), radius(i)});
                }
            }
        }
        for (std::size_t i = 0; i < n; ++i) {
            extended.push_back({s[i], glm::dvec3(points[i]), radius(i)});
        }
        for (std::size_t i = n - 1; i-- > 0;) { // past the end
            const double past = length - s[i];
            if (closed) {
                if (s[i] > 0.0 && s[i] <= window) {
                    extended.push_back({length + s[i], glm::dvec3(points[i]), radius(i)});
                }
                continue;
            }
            if (past > window) {
                break;
            }
            extended.push_back({length + past,
                                2.0 * glm::dvec3(points.back()) - glm::dvec3(points[i]),
                                2.0 * radius(n - 1) - radius(i)});
        }
        std::sort(extended.begin(), extended.end(),
                  [](const Sample& a, const Sample& b) { return a.s < b.s; });

        std::vector<glm::vec3> smoothed(n);
        std::vector<float> smoothedRadii(radii.empty() ? 0 : n);
        std::size_t low = 0;
        for (std::size_t i = 0; i < n; ++i) {
            const bool end = i == 0 || i == n - 1;
            if (end && !closed) {
                smoothed[i] = points[i];
                if (!radii.empty()) {
                    smoothedRadii[i] = radii[i];
                }
                continue;
            }
            while (low < extended.size() && extended[low].s < s[i] - window) {
                ++low;
            }
            glm::dvec3 sum(0.0);
            double radiusSum = 0.0;
            double weight = 0.0;
            for (std::size_t j = low; j < extended.size() && extended[j].s <= s[i] + window; ++j) {
                const double u = (extended[j].s - s[i]) / sigma;
                const double w = std::exp(-0.5 * u * u);
                sum += w * extended[j].p;
                radiusSum += w * extended[j].r;
                weight += w;
            }
            smoothed[i] = glm::vec3(sum / weight);
            if (!radii.empty()) {
                smoothedRadii[i] = static_cast<float>(std::max(0.0, radiusSum / weight));
            }
        }
        if (closed) {
            smoothed.back() = smoothed.front();
            if (!radii.empty()) {
                smoothedRadii.back() = smoothedRadii.front();
            }
        }
        out.addFibre(id, smoothed, smoothedRadii);
    }
    return out;
}

} // namespace marion
