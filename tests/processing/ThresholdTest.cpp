#include <marion/core/Error.h>
#include <marion/processing/ConnectedComponents.h>
#include <marion/processing/Threshold.h>

#include <gtest/gtest.h>

#include <random>

namespace marion {
namespace {

TEST(ThresholdTest, OtsuSeparatesTwoPopulations) {
    Volume volume({40, 40, 10}, VoxelType::UInt8);
    std::mt19937 random(7);
    std::normal_distribution<double> dark(40.0, 8.0);
    std::normal_distribution<double> bright(180.0, 12.0);
    auto& voxels = volume.voxels<std::uint8_t>();
    for (std::size_t i = 0; i < voxels.size(); ++i) {
        const double v = (i % 40) < 12 ? bright(random) : dark(random);
        voxels[i] = static_cast<std::uint8_t>(std::clamp(v, 0.0, 255.0));
    }
    const double t = otsuThreshold(volume);
    // Between the classes, more than 3 sigma from each mean.
    EXPECT_GT(t, 40.0 + 3 * 8.0);
    EXPECT_LT(t, 180.0 - 3 * 12.0);
    const Volume mask = binarize(volume, t);
    EXPECT_NEAR(static_cast<double>(countNonZero(mask)), 12.0 * 40 * 10, 0.01 * 12 * 40 * 10);
}

TEST(ThresholdTest, OtsuOnSixteenBitAndFloatData) {
    Volume sixteen({10, 10, 2}, VoxelType::UInt16);
    auto& s = sixteen.voxels<std::uint16_t>();
    for (std::size_t i = 0; i < s.size(); ++i) {
        s[i] = i < 50 ? 0 : 65535;
    }
    const double t16 = otsuThreshold(sixteen);
    EXPECT_GE(t16, 0.0);
    EXPECT_LT(t16, 65535.0);
    EXPECT_EQ(countNonZero(binarize(sixteen, t16)), 150u);

    Volume floats({4, 4, 4}, VoxelType::Float32);
    auto& f = floats.voxels<float>();
    for (std::size_t i = 0; i < f.size(); ++i) {
        f[i] = i % 2 == 0 ? -1.5f : 2.5f;
    }
    const double tf = otsuThreshold(floats);
    EXPECT_GE(tf, -1.5);
    EXPECT_LT(tf, 2.5);
    EXPECT_EQ(countNonZero(binarize(floats, tf)), 32u);
}

TEST(ThresholdTest, ConstantVolumeGivesAnEmptyMask) {
    Volume volume({5, 5, 5}, VoxelType::UInt8);
    for (auto& v : volume.voxels<std::uint8_t>()) {
        v = 77;
    }
    const double t = otsuThreshold(volume);
    EXPECT_EQ(t, 77.0);
    EXPECT_EQ(countNonZero(binarize(volume, t)), 0u);
    EXPECT_THROW((void)otsuThreshold(volume, 1), DataError);
}

Volume maskWith(glm::ivec3 dims, std::initializer_list<glm::ivec3> on) {
    Volume mask(dims, VoxelType::UInt8);
    for (const glm::ivec3& p : on) {
        mask.voxels<std::uint8_t>()[mask.index(p.x, p.y, p.z)] = 1;
    }
    return mask;
}

TEST(ConnectedComponentsTest, ConnectivityDecidesWhatTouches) {
    // Two voxels sharing only a corner, and one far away.
    const Volume mask = maskWith({6, 6, 6}, {{1, 1, 1}, {2, 2, 2}, {5, 5, 5}});
    EXPECT_EQ(labelComponents(mask, Connectivity::Face6).count(), 3u);
    const ComponentLabels full = labelComponents(mask, Connectivity::Full26);
    EXPECT_EQ(full.count(), 2u);
    EXPECT_EQ(full.sizes[1], 2u);
    EXPECT_EQ(full.sizes[2], 1u);
    EXPECT_EQ(full.labels[mask.index(1, 1, 1)], 1u) << "labels follow raster order";
    EXPECT_EQ(full.labels[mask.index(5, 5, 5)], 2u);
}

TEST(ConnectedComponentsTest, UShapesMergeIntoOneLabel) {
    // A U: two arms joined at the bottom; raster order meets the arms first.
    Volume mask({5, 5, 1}, VoxelType::UInt8);
    for (int y = 0; y < 5; ++y) {
        mask.voxels<std::uint8_t>()[mask.index(0, y, 0)] = 1;
        mask.voxels<std::uint8_t>()[mask.index(4, y, 0)] = 1;
    }
    for (int x = 0; x < 5; ++x) {
        mask.voxels<std::uint8_t>()[mask.index(x, 4, 0)] = 1;
    }
    const ComponentLabels labels = labelComponents(mask, Connectivity::Face6);
    EXPECT_EQ(labels.count(), 1u);
    EXPECT_EQ(labels.sizes[1], 13u);
}

TEST(ConnectedComponentsTest, SmallComponentsGoAndTheLargestStays) {
    Volume mask({20, 20, 4}, VoxelType::UInt8);
    auto& voxels = mask.voxels<std::uint8_t>();
    for (int z = 0; z < 4; ++z) {
        for (int y = 2; y < 12; ++y) {
            for (int x = 2; x < 12; ++x) {
                voxels[mask.index(x, y, z)] = 1; // 400 voxels
            }
        }
    }
    voxels[mask.index(18, 18, 0)] = 1; // a speck
    voxels[mask.index(15, 2, 1)] = 1;
    voxels[mask.index(15, 3, 1)] = 1; // a pair
    EXPECT_EQ(countNonZero(removeSmallComponents(mask, 2, Connectivity::Face6)), 402u);
    EXPECT_EQ(countNonZero(removeSmallComponents(mask, 3, Connectivity::Face6)), 400u);
    EXPECT_EQ(countNonZero(keepLargestComponent(mask, Connectivity::Full26)), 400u);
    EXPECT_EQ(countNonZero(
                  keepLargestComponent(Volume({3, 3, 3}, VoxelType::UInt8), Connectivity::Face6)),
              0u);
}

} // namespace
} // namespace marion
