#include <marion/processing/DistanceTransform.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace marion {
namespace {

// Brute force: the distance from every voxel to the nearest marked one.
std::vector<float> bruteForce(const Volume& mask, bool toMask) {
    const glm::ivec3 d = mask.dims();
    const glm::vec3 s = mask.voxelSizeUm();
    std::vector<glm::vec3> marked;
    for (int z = 0; z < d.z; ++z) {
        for (int y = 0; y < d.y; ++y) {
            for (int x = 0; x < d.x; ++x) {
                if ((mask.valueAt(x, y, z) != 0.0f) == toMask) {
                    marked.emplace_back(glm::vec3(x, y, z) * s);
                }
            }
        }
    }
    std::vector<float> out(mask.voxelCount(), std::numeric_limits<float>::infinity());
    for (int z = 0; z < d.z; ++z) {
        for (int y = 0; y < d.y; ++y) {
            for (int x = 0; x < d.x; ++x) {
                for (const glm::vec3& m : marked) {
                    float& o = out[mask.index(x, y, z)];
                    o = std::min(o, glm::distance(glm::vec3(x, y, z) * s, m));
                }
            }
        }
    }
    return out;
}

Volume randomMask(glm::ivec3 dims, glm::vec3 voxel, double density, std::uint64_t seed) {
    Volume mask(dims, VoxelType::UInt8, voxel);
    auto& v = mask.voxels<std::uint8_t>();
    for (std::size_t i = 0; i < v.size(); ++i) {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        v[i] = double(seed % 10000) < density * 10000.0 ? 1 : 0;
    }
    return mask;
}

TEST(DistanceTransformTest, EqualsBruteForceOnAnisotropicVoxels) {
    for (const double density : {0.002, 0.02, 0.3}) {
        const Volume mask = randomMask({17, 13, 9}, {0.054f, 0.054f, 0.29f}, density, 42);
        for (const bool toMask : {true, false}) {
            const Volume d = toMask ? distanceToMask(mask) : distanceToBackground(mask);
            const std::vector<float> expected = bruteForce(mask, toMask);
            const auto& got = d.voxels<float>();
            for (std::size_t i = 0; i < expected.size(); ++i) {
                if (std::isinf(expected[i])) {
                    EXPECT_TRUE(std::isinf(got[i])) << i;
                } else {
                    ASSERT_NEAR(got[i], expected[i], 1e-4f * (1.0f + expected[i]))
                        << "voxel " << i << " density " << density << " toMask " << toMask;
                }
            }
        }
    }
}

TEST(DistanceTransformTest, DegenerateMasks) {
    const Volume empty({5, 4, 3}, VoxelType::UInt8, {0.1f, 0.2f, 0.3f});
    const Volume toEmpty = distanceToMask(empty);
    for (const float d : toEmpty.voxels<float>()) {
        EXPECT_TRUE(std::isinf(d) && d > 0.0f);
    }
    const Volume inside = distanceToBackground(empty);
    for (const float d : inside.voxels<float>()) {
        EXPECT_EQ(d, 0.0f);
    }
    // One voxel, one line: a single column of 1 x 1 x n.
    Volume line({1, 1, 6}, VoxelType::UInt8, {1.0f, 1.0f, 0.5f});
    line.voxels<std::uint8_t>()[2] = 1;
    const Volume d = distanceToMask(line);
    EXPECT_FLOAT_EQ(d.voxels<float>()[0], 1.0f);
    EXPECT_FLOAT_EQ(d.voxels<float>()[5], 1.5f);
    EXPECT_EQ(d.dims(), line.dims());
    EXPECT_EQ(d.voxelSizeUm(), line.voxelSizeUm());
}

} // namespace
} // namespace marion
