#include <marion/core/Parallel.h>
#include <marion/processing/DistanceTransform.h>

#include <cmath>
#include <limits>
#include <vector>

namespace marion {
namespace {

constexpr float INF = std::numeric_limits<float>::infinity();

// One line of squared distances `f` (INF where there is no feature) replaced
// by min_q (spacing * (p - q))^2 + f(q); `v`, `z` are scratch of n and n + 1.
void envelope(std::vector<float>& f, float spacing, std::vector<int>& v, std::vector<float>& z,
              std::vector<float>& out) {
    const int n = static_cast<int>(f.size());
    const float s2 = spacing * spacing;
    int k = -1;
    for (int q = 0; q < n; ++q) {
        if (f[static_cast<std::size_t>(q)] == INF) {
            continue;
        }
        // Intersection of parabola q with the envelope's last, in index units.
        float cross = -INF;
        while (k >= 0) {
            const int p = v[static_cast<std::size_t>(k)];
            cross = ((f[static_cast<std::size_t>(q)] + s2 * float(q) * float(q)) -
                     (f[static_cast<std::size_t>(p)] + s2 * float(p) * float(p))) /
                    (2.0f * s2 * float(q - p));
            if (cross > z[static_cast<std::size_t>(k)]) {
                break;
            }
            --k;
        }
        ++k;
        v[static_cast<std::size_t>(k)] = q;
        z[static_cast<std::size_t>(k)] = k == 0 ? -INF : cross;
        z[static_cast<std::size_t>(k) + 1] = INF;
    }
    if (k < 0) {
        std::fill(out.begin(), out.end(), INF);
        return;
    }
    int j = 0;
    for (int p = 0; p < n; ++p) {
        while (z[static_cast<std::size_t>(j) + 1] < float(p)) {
            ++j;
        }
        const int q = v[static_cast<std::size_t>(j)];
        const float d = spacing * float(p - q);
        out[static_cast<std::size_t>(p)] = d * d + f[static_cast<std::size_t>(q)];
    }
}

// Squared distances along `axis` of `field`, in place, line by line.
void transformAxis(PagedArray<float>& field, glm::ivec3 dims, int axis, float spacing) {
    const int n = dims[axis];
    const int a = axis == 0 ? 1 : 0;
    const int b = axis == 2 ? 1 : 2;
    const std::size_t lines = std::size_t(dims[a]) * std::size_t(dims[b]);
    const auto nx = static_cast<std::size_t>(dims.x);
    const auto ny = static_cast<std::size_t>(dims.y);
    const std::size_t stride[3] = {1, nx, nx * ny};
    const auto length = static_cast<std::size_t>(n);
    detail::parallelFor(lines, [&](std::size_t begin, std::size_t end) {
        std::vector<float> f(length);
        std::vector<float> out(length);
        std::vector<float> z(length + 1);
        std::vector<int> v(length);
        for (std::size_t line = begin; line < end; ++line) {
            const std::size_t ia = line % std::size_t(dims[a]);
            const std::size_t ib = line / std::size_t(dims[a]);
            const std::size_t base = ia * stride[a] + ib * stride[b];
            for (int i = 0; i < n; ++i) {
                f[std::size_t(i)] = field[base + std::size_t(i) * stride[axis]];
            }
            envelope(f, spacing, v, z, out);
            for (int i = 0; i < n; ++i) {
                field[base + std::size_t(i) * stride[axis]] = out[std::size_t(i)];
            }
        }
    });
}

Volume transform(const Volume& mask, bool toMask) {
    Volume result(mask.dims(), VoxelType::Float32, mask.voxelSizeUm(), mask.originUm());
    result.setName(mask.name());
    PagedArray<float>& field = result.voxels<float>();
    mask.visit([&](const auto& voxels) {
        for (std::size_t i = 0; i < voxels.size(); ++i) {
            const bool on = voxels[i] != 0;
            field[i] = on == toMask ? 0.0f : INF;
        }
    });
    const glm::ivec3 dims = mask.dims();
    const glm::vec3 spacing = mask.voxelSizeUm();
    for (int axis = 0; axis < 3; ++axis) {
        transformAxis(field, dims, axis, spacing[axis]);
    }
    field.forEachBlock([](std::span<float> block, std::size_t) {
        for (float& d : block) {
            d = std::sqrt(d);
        }
    });
    return result;
}

} // namespace

Volume distanceToMask(const Volume& mask) {
    return transform(mask, true);
}

Volume distanceToBackground(const Volume& mask) {
    return transform(mask, false);
}

} // namespace marion
