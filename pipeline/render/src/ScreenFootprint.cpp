#include <marion/render/ScreenFootprint.h>

#include <glm/common.hpp>
#include <glm/mat4x4.hpp>
#include <glm/vec2.hpp>
#include <glm/vec4.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace marion {

std::vector<Bounds> clusterBounds(const PagedArray<glm::vec3>& points, int cellsPerAxis) {
    if (points.empty()) {
        return {};
    }
    // Not boundsOf(): min and max pass a NaN by.
    bool finite = true;
    points.forEachBlock([&finite](std::span<const glm::vec3> block, std::size_t) {
        for (const glm::vec3& p : block) {
            finite = finite && std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
        }
    });
    if (!finite) {
        const float nan = std::numeric_limits<float>::quiet_NaN();
        return {Bounds{glm::vec3(nan), glm::vec3(nan)}};
    }
    const Bounds whole = boundsOf(points);
    const int n = std::clamp(cellsPerAxis, 1, 64);
    // In double: the cell of a point must not depend on float rounding of
    // the scale (a point on the far face lands in the last cell by the clamp).
    const glm::dvec3 origin(whole.min);
    const glm::dvec3 extent = glm::dvec3(whole.max) - origin;
    const glm::dvec3 scale(extent.x > 0.0 ? n / extent.x : 0.0, extent.y > 0.0 ? n / extent.y : 0.0,
                           extent.z > 0.0 ? n / extent.z : 0.0);
    const auto cells = static_cast<std::size_t>(n);
    std::vector<Bounds> grid(cells * cells * cells);
    std::vector<bool> used(grid.size(), false);
    points.forEachBlock([&](std::span<const glm::vec3> block, std::size_t) {
        for (const glm::vec3& p : block) {
            const glm::dvec3 at = (glm::dvec3(p) - origin) * scale;
            const auto cell = [n](double c) {
                return static_cast<std::size_t>(std::clamp(static_cast<int>(c), 0, n - 1));
            };
            const std::size_t index = (cell(at.z) * cells + cell(at.y)) * cells + cell(at.x);
            if (!used[index]) {
                used[index] = true;
                grid[index] = {p, p};
            } else {
                grid[index].min = glm::min(grid[index].min, p);
                grid[index].max = glm::max(grid[index].max, p);
            }
        }
    });
    std::vector<Bounds> boxes;
    for (std::size_t i = 0; i < grid.size(); ++i) {
        if (used[i]) {
            boxes.push_back(grid[i]);
        }
    }
    return boxes;
}

namespace {

enum class Projected { Inside, Clipped, Straddles };

// Widens [low, high] (window coordinates of fragment centres) by the box
// [lo, hi]'s corners when it lies beyond the near plane; a box wholly nearer
// is clipped away and adds nothing; one through the near plane is clipped
// into a shape its corners do not bound.
Projected widen(const glm::dmat4& toEye, const glm::dmat4& toClip, double nearPlane,
                glm::dvec2 extent, const glm::dvec3& lo, const glm::dvec3& hi, glm::dvec2& low,
                glm::dvec2& high) {
    glm::dvec2 boxLow = low;
    glm::dvec2 boxHigh = high;
    int nearer = 0;
    for (int corner = 0; corner < 8; ++corner) {
        const glm::dvec4 point((corner & 1) != 0 ? hi.x : lo.x, (corner & 2) != 0 ? hi.y : lo.y,
                               (corner & 4) != 0 ? hi.z : lo.z, 1.0);
        const double eyeDepth = -(toEye * point).z;
        const glm::dvec4 clip = toClip * point;
        if (!(eyeDepth >= nearPlane) || !(clip.w > 0.0)) {
            ++nearer;
            continue;
        }
        // Clamped to a little beyond the frame before anything becomes an
        // integer: a corner far off to the side projects very far.
        const glm::dvec2 window = glm::clamp((glm::dvec2(clip) / clip.w * 0.5 + 0.5) * extent,
                                             glm::dvec2(-4.0), extent + 4.0);
        boxLow = glm::min(boxLow, window);
        boxHigh = glm::max(boxHigh, window);
    }
    if (nearer == 8) {
        return Projected::Clipped;
    }
    if (nearer > 0) {
        return Projected::Straddles;
    }
    low = boxLow;
    high = boxHigh;
    return Projected::Inside;
}

} // namespace

PixelRect screenFootprint(const FrameView& view, Extent size, std::span<const Bounds> boxes,
                          float marginUm) noexcept {
    if (size.empty()) {
        return {};
    }
    const PixelRect whole = PixelRect::of(size);
    const double margin = std::isfinite(marginUm) ? std::max(static_cast<double>(marginUm), 0.0)
                                                  : std::numeric_limits<double>::infinity();
    // In double: with a near plane of 1e-4 and a far one of 1e6 the
    // projection's entries span ten orders of magnitude.
    const glm::dmat4 toEye(view.view);
    const glm::dmat4 toClip = glm::dmat4(view.projection) * toEye;
    const double nearPlane = static_cast<double>(view.depth.nearPlane);
    const glm::dvec2 extent(size.width, size.height);
    glm::dvec2 low(std::numeric_limits<double>::infinity());
    glm::dvec2 high(-std::numeric_limits<double>::infinity());
    for (const Bounds& box : boxes) {
        const glm::dvec3 lo = glm::dvec3(box.min) - margin;
        const glm::dvec3 hi = glm::dvec3(box.max) + margin;
        for (int axis = 0; axis < 3; ++axis) {
            if (!std::isfinite(lo[axis]) || !std::isfinite(hi[axis])) {
                return whole;
            }
        }
        if (lo.x > hi.x || lo.y > hi.y || lo.z > hi.z) {
            continue;
        }
        if (widen(toEye, toClip, nearPlane, extent, lo, hi, low, high) == Projected::Straddles) {
            return whole;
        }
    }
    if (!(low.x <= high.x)) {
        return {}; // no box
    }
    // A fragment is covered when its centre is: the pixels from
    // floor(low - 0.5) to ceil(high - 0.5), and one more on each side for the
    // GPU's float transform against this double one.
    const glm::dvec2 first = glm::floor(low) - 2.0;
    const glm::dvec2 end = glm::ceil(high) + 2.0;
    const PixelRect rect{static_cast<int>(first.x), static_cast<int>(first.y),
                         static_cast<int>(end.x - first.x), static_cast<int>(end.y - first.y)};
    return grow(rect, 0, size);
}

PixelRect screenFootprint(const FrameView& view, Extent size, const glm::vec3& lo,
                          const glm::vec3& hi) noexcept {
    const Bounds box{lo, hi};
    return screenFootprint(view, size, std::span<const Bounds>(&box, 1));
}

} // namespace marion
