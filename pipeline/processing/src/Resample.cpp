#include <marion/core/Error.h>
#include <marion/core/Parallel.h>
#include <marion/processing/Resample.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

namespace marion {

Volume resampleVolume(const Volume& volume, glm::vec3 voxelSizeUm) {
    for (int axis = 0; axis < 3; ++axis) {
        if (!std::isfinite(voxelSizeUm[axis]) || !(voxelSizeUm[axis] > 0.0f)) {
            throw DataError("re-sampling needs a finite, positive voxel size");
        }
    }
    const glm::ivec3 inDims = volume.dims();
    const glm::vec3 inVoxel = volume.voxelSizeUm();
    // Number of new voxel centres that fit between the first and last old ones.
    // Counted in double first: a tiny voxel size must not overflow an int.
    glm::dvec3 counts;
    for (int axis = 0; axis < 3; ++axis) {
        const double extent =
            static_cast<double>(inDims[axis] - 1) * static_cast<double>(inVoxel[axis]);
        counts[axis] = std::floor(extent / static_cast<double>(voxelSizeUm[axis]) + 1e-6) + 1.0;
    }
    if (counts.x * counts.y * counts.z > static_cast<double>(Volume::MAX_VOXELS)) {
        throw DataError("re-sampling to " + std::to_string(voxelSizeUm.x) +
                        " µm voxels would exceed " + std::to_string(Volume::MAX_VOXELS) +
                        " voxels");
    }
    const glm::ivec3 outDims(counts);
    Volume out(outDims, VoxelType::Float32, voxelSizeUm, volume.originUm());
    out.setName(volume.name());
    auto& target = out.voxels<float>();
    const glm::vec3 step = voxelSizeUm / inVoxel; // in old voxels per new voxel

    // Per axis: the two source indices and the weight of the second, for every new index.
    struct Tap {
        int low;
        int high;
        float t;
    };
    std::array<std::vector<Tap>, 3> taps;
    for (int axis = 0; axis < 3; ++axis) {
        taps[static_cast<std::size_t>(axis)].resize(static_cast<std::size_t>(outDims[axis]));
        for (int i = 0; i < outDims[axis]; ++i) {
            const double x = std::min(static_cast<double>(i) * static_cast<double>(step[axis]),
                                      static_cast<double>(inDims[axis] - 1));
            const int low = static_cast<int>(std::floor(x));
            const int high = std::min(low + 1, inDims[axis] - 1);
            taps[static_cast<std::size_t>(axis)][static_cast<std::size_t>(i)] = {
                low, high, static_cast<float>(x - low)};
        }
    }
    const Volume source = volume.type() == VoxelType::Float32 ? Volume(volume) : volume.toFloat();
    const auto& in = source.voxels<float>();
    detail::parallelFor(static_cast<std::size_t>(outDims.z), [&](std::size_t z0, std::size_t z1) {
        for (std::size_t z = z0; z < z1; ++z) {
            const Tap tz = taps[2][z];
            for (int y = 0; y < outDims.y; ++y) {
                const Tap ty = taps[1][static_cast<std::size_t>(y)];
                for (int x = 0; x < outDims.x; ++x) {
                    const Tap tx = taps[0][static_cast<std::size_t>(x)];
                    const auto at = [&](int xi, int yi, int zi) {
                        return in[source.index(xi, yi, zi)];
                    };
                    const float c00 = at(tx.low, ty.low, tz.low) * (1 - tx.t) +
                                      at(tx.high, ty.low, tz.low) * tx.t;
                    const float c10 = at(tx.low, ty.high, tz.low) * (1 - tx.t) +
                                      at(tx.high, ty.high, tz.low) * tx.t;
                    const float c01 = at(tx.low, ty.low, tz.high) * (1 - tx.t) +
                                      at(tx.high, ty.low, tz.high) * tx.t;
                    const float c11 = at(tx.low, ty.high, tz.high) * (1 - tx.t) +
                                      at(tx.high, ty.high, tz.high) * tx.t;
                    const float c0 = c00 * (1 - ty.t) + c10 * ty.t;
                    const float c1 = c01 * (1 - ty.t) + c11 * ty.t;
                    target[out.index(x, y, static_cast<int>(z))] = c0 * (1 - tz.t) + c1 * tz.t;
                }
            }
        }
    });
    return out;
}

} // namespace marion
