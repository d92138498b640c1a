#include <marion/core/Error.h>
#include <marion/processing/Gaussian.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace marion {
namespace {

Volume impulse(glm::ivec3 dims, glm::ivec3 at, glm::vec3 voxel) {
    Volume volume(dims, VoxelType::Float32, voxel);
    volume.voxels<float>()[volume.index(at.x, at.y, at.z)] = 1.0f;
    return volume;
}

double sum(const Volume& volume) {
    double total = 0.0;
    for (const float v : volume.voxels<float>()) {
        total += double(v);
    }
    return total;
}

TEST(GaussianTest, ConstantVolumeStaysConstantUpToTheBorders) {
    Volume volume({17, 9, 5}, VoxelType::UInt16, {0.054f, 0.054f, 0.29f});
    for (auto& v : volume.voxels<std::uint16_t>()) {
        v = 65535; // full 16-bit range
    }
    const Volume blurred = gaussianBlur(volume, {0.2f, 0.2f, 0.6f});
    for (const float v : blurred.voxels<float>()) {
        ASSERT_NEAR(v, 65535.0f, 0.02f) << "normalised borders must not darken";
    }
}

TEST(GaussianTest, ImpulseResponseHasThePhysicalSigmaOnEveryAxis) {
    // Anisotropic voxels: the same 0.3 µm is 5.6 voxels in x/y and ~1 in z.
    const glm::vec3 voxel{0.054f, 0.054f, 0.29f};
    const Volume blurred =
        gaussianBlur(impulse({81, 81, 21}, {40, 40, 10}, voxel), glm::vec3(0.3f));
    EXPECT_NEAR(sum(blurred), 1.0, 1e-4) << "mass is kept away from the borders";
    for (int axis = 0; axis < 3; ++axis) {
        double second = 0.0;
        double mass = 0.0;
        const glm::ivec3 dims = blurred.dims();
        for (int z = 0; z < dims.z; ++z) {
            for (int y = 0; y < dims.y; ++y) {
                for (int x = 0; x < dims.x; ++x) {
                    const glm::ivec3 c{x - 40, y - 40, z - 10};
                    const double d = c[axis] * static_cast<double>(voxel[axis]);
                    const auto w = static_cast<double>(blurred.valueAt(x, y, z));
                    second += w * d * d;
                    mass += w;
                }
            }
        }
        // The z kernel is sampled at ~1 voxel per sigma, so its variance
        // carries the sampling error of a coarse Gaussian (a few percent).
        EXPECT_NEAR(std::sqrt(second / mass), 0.3, axis == 2 ? 0.02 : 0.003) << "axis " << axis;
    }
}

TEST(GaussianTest, ZeroSigmaIsTheIdentity) {
    Volume volume({6, 5, 4}, VoxelType::UInt8);
    auto& voxels = volume.voxels<std::uint8_t>();
    for (std::size_t i = 0; i < voxels.size(); ++i) {
        voxels[i] = static_cast<std::uint8_t>(i * 37 % 251);
    }
    const Volume same = gaussianBlur(volume, glm::vec3(0.0f));
    for (std::size_t i = 0; i < voxels.size(); ++i) {
        ASSERT_EQ(same.voxels<float>()[i], float(voxels[i]));
    }
}

TEST(GaussianTest, SigmaLargerThanTheVolumeConvergesToTheMean) {
    Volume volume({8, 6, 4}, VoxelType::Float32);
    auto& voxels = volume.voxels<float>();
    double mean = 0.0;
    for (std::size_t i = 0; i < voxels.size(); ++i) {
        voxels[i] = static_cast<float>(i % 7);
        mean += double(voxels[i]);
    }
    mean /= static_cast<double>(voxels.size());
    const Volume blurred = gaussianBlur(volume, glm::vec3(1.0e4f));
    for (const float v : blurred.voxels<float>()) {
        ASSERT_TRUE(std::isfinite(v));
        ASSERT_NEAR(v, mean, 1e-3);
    }
}

TEST(GaussianTest, ResultIsSymmetricForASymmetricInput) {
    const Volume blurred =
        gaussianBlur(impulse({21, 21, 21}, {10, 10, 10}, glm::vec3(1.0f)), glm::vec3(2.0f));
    for (int d = 1; d <= 10; ++d) {
        EXPECT_NEAR(blurred.valueAt(10 - d, 10, 10), blurred.valueAt(10 + d, 10, 10), 1e-7f);
        EXPECT_NEAR(blurred.valueAt(10, 10 - d, 10), blurred.valueAt(10, 10, 10 + d), 1e-7f);
    }
}

TEST(GaussianTest, MultiBlockVolumesMatchTheSingleBlockResult) {
    // A slice of 37 x 29 floats straddles 4 MiB block boundaries at odd
    // offsets when the volume is deep enough: compare a deep volume's slices.
    Volume deep({37, 29, 1100}, VoxelType::Float32);
    auto& voxels = deep.voxels<float>();
    ASSERT_GT(voxels.blockCount(), 1u);
    for (std::size_t i = 0; i < voxels.size(); ++i) {
        voxels[i] = static_cast<float>((i * 2654435761u) % 1000) / 1000.0f;
    }
    const Volume blurred = gaussianBlur(deep, {1.5f, 1.5f, 0.0f});
    Volume single({37, 29, 1}, VoxelType::Float32);
    const std::size_t slice = 37 * 29;
    const std::size_t z = 1000; // well past the first block
    for (std::size_t i = 0; i < slice; ++i) {
        single.voxels<float>()[i] = voxels[z * slice + i];
    }
    const Volume reference = gaussianBlur(single, {1.5f, 1.5f, 0.0f});
    for (std::size_t i = 0; i < slice; ++i) {
        ASSERT_FLOAT_EQ(blurred.voxels<float>()[z * slice + i], reference.voxels<float>()[i]);
    }
}

TEST(GaussianTest, BadSigmaIsADataError) {
    const Volume volume({2, 2, 2}, VoxelType::UInt8);
    EXPECT_THROW((void)gaussianBlur(volume, {-1.0f, 0.0f, 0.0f}), DataError);
    EXPECT_THROW((void)gaussianBlur(volume, {std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f}),
                 DataError);
    EXPECT_THROW((void)gaussianBlur(volume, glm::vec3(1.0f), {.truncate = 0.0}), DataError);
}

} // namespace
} // namespace marion
