#pragma once
// Small deterministic volumes for renderer tests: Gaussian blobs with noise,
// like a few stained nuclei in a noisy confocal stack.

#include <marion/data/Volume.h>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace marion::test {

// A uint8 volume of `dims` with anisotropic voxels (0.1 x 0.1 x 0.25 µm
// unless given) holding four Gaussian blobs of different sizes and
// brightness plus uniform noise of +-12 (xorshift, fixed seed).
[[nodiscard]] inline Volume makeBlobVolume(glm::ivec3 dims = {96, 80, 40},
                                           glm::vec3 voxelSizeUm = {0.1f, 0.1f, 0.25f},
                                           glm::vec3 originUm = {0.0f, 0.0f, 0.0f}) {
    Volume volume(dims, VoxelType::UInt8, voxelSizeUm, originUm);
    volume.setName("blobs");
    struct Blob {
        glm::vec3 centre; // fraction of the box
        float sigma;      // fraction of the box's smallest side
        float peak;
    };
    const Blob blobs[] = {
        {{0.35f, 0.40f, 0.45f}, 0.16f, 230.0f},
        {{0.68f, 0.62f, 0.55f}, 0.10f, 200.0f},
        {{0.55f, 0.25f, 0.70f}, 0.07f, 250.0f},
        {{0.25f, 0.75f, 0.30f}, 0.06f, 170.0f},
    };
    const glm::vec3 size = glm::vec3(dims) * voxelSizeUm;
    const float side = std::min({size.x, size.y, size.z});
    std::uint64_t state = 0x9e3779b97f4a7c15ull;
    auto& voxels = volume.voxels<std::uint8_t>();
    for (int z = 0; z < dims.z; ++z) {
        for (int y = 0; y < dims.y; ++y) {
            for (int x = 0; x < dims.x; ++x) {
                const glm::vec3 p = (glm::vec3(x, y, z) + 0.5f) * voxelSizeUm;
                float value = 0.0f;
                for (const Blob& blob : blobs) {
                    const float sigma = blob.sigma * side;
                    const glm::vec3 d = p - blob.centre * size;
                    value += blob.peak * std::exp(-glm::dot(d, d) / (2.0f * sigma * sigma));
                }
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                const float noise = static_cast<float>(state % 25u) - 12.0f;
                voxels[volume.index(x, y, z)] =
                    static_cast<std::uint8_t>(std::clamp(value + 12.0f + noise, 0.0f, 255.0f));
            }
        }
    }
    return volume;
}

} // namespace marion::test
