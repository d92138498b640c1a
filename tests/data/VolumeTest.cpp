#include <marion/core/Error.h>
#include <marion/data/FibreSet.h>
#include <marion/data/Volume.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace marion {
namespace {

TEST(VolumeTest, GeometryAndIndexing) {
    Volume volume({4, 3, 2}, VoxelType::UInt16, {0.054f, 0.054f, 0.29f}, {1.0f, 2.0f, 3.0f});
    EXPECT_EQ(volume.voxelCount(), 24u);
    EXPECT_EQ(volume.type(), VoxelType::UInt16);
    EXPECT_EQ(volume.index(1, 2, 1), 1u + 4u * (2u + 3u * 1u));
    EXPECT_TRUE(volume.contains(3, 2, 1));
    EXPECT_FALSE(volume.contains(4, 0, 0));
    EXPECT_FALSE(volume.contains(0, -1, 0));
    EXPECT_NEAR(volume.sizeUm().z, 0.58f, 1e-6f);
    EXPECT_EQ(volume.byteSize(), 48u);
}

TEST(VolumeTest, ValueRangeAndFloatCopyAtFullSixteenBitRange) {
    Volume volume({8, 8, 8}, VoxelType::UInt16);
    auto& voxels = volume.voxels<std::uint16_t>();
    voxels[0] = 0;
    voxels[100] = 65535;
    voxels[200] = 12345;
    volume.setName("mitochondria");
    const ValueRange range = volume.valueRange();
    EXPECT_EQ(range.min, 0.0);
    EXPECT_EQ(range.max, 65535.0);
    const Volume asFloat = volume.toFloat();
    EXPECT_EQ(asFloat.type(), VoxelType::Float32);
    EXPECT_EQ(asFloat.voxels<float>()[100], 65535.0f);
    EXPECT_EQ(asFloat.valueAt(0, 1, 3), 12345.0f); // index 200 = 0 + 8 * (1 + 8 * 3)
    EXPECT_EQ(asFloat.name(), "mitochondria");
}

TEST(VolumeTest, BadGeometryIsADataError) {
    EXPECT_THROW(Volume({0, 4, 4}, VoxelType::UInt8), DataError);
    EXPECT_THROW(Volume({-1, 4, 4}, VoxelType::UInt8), DataError);
    EXPECT_THROW(Volume({1 << 20, 1 << 20, 1 << 20}, VoxelType::UInt8), DataError);
    EXPECT_THROW(Volume({2, 2, 2}, VoxelType::UInt8, {0.0f, 1.0f, 1.0f}), DataError);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(Volume({2, 2, 2}, VoxelType::UInt8, {1.0f, nan, 1.0f}), DataError);
    Volume fine({2, 2, 2}, VoxelType::Float32);
    EXPECT_THROW(fine.setVoxelSizeUm({1.0f, 1.0f, -2.0f}), DataError);
}

TEST(FibreSetTest, FibresKeepTheirIdsPointsAndLengths) {
    FibreSet set;
    const glm::vec3 a[] = {{0, 0, 0}, {3, 0, 0}, {3, 4, 0}};
    const glm::vec3 b[] = {{1, 1, 1}};
    set.addFibre(7, a);
    set.addFibre(9, b);
    set.addFibre(11, {});
    EXPECT_EQ(set.fibreCount(), 3u);
    EXPECT_EQ(set.vertexCount(), 4u);
    EXPECT_EQ(set.fibres()[1].id, 9u);
    EXPECT_EQ(set.fibres()[1].first, 3u);
    EXPECT_DOUBLE_EQ(set.length(0), 7.0);
    EXPECT_DOUBLE_EQ(set.length(1), 0.0) << "a one-point fibre has no length";
    EXPECT_DOUBLE_EQ(set.length(2), 0.0) << "an empty fibre has no length";
    EXPECT_DOUBLE_EQ(set.totalLength(), 7.0);
    EXPECT_EQ(set.fibrePoints(0)[2], glm::vec3(3, 4, 0));
    EXPECT_FALSE(set.hasRadii());
    EXPECT_EQ(set.bounds().max, glm::vec3(3, 4, 1));
}

TEST(FibreSetTest, RadiiAreAllOrNothing) {
    FibreSet set;
    const glm::vec3 p[] = {{0, 0, 0}, {1, 0, 0}};
    const float r[] = {0.1f, 0.2f};
    set.addFibre(0, p, r);
    EXPECT_TRUE(set.hasRadii());
    EXPECT_EQ(set.fibreRadii(0)[1], 0.2f);
    EXPECT_THROW(set.addFibre(1, p), DataError);
    const float wrongCount[] = {0.1f};
    EXPECT_THROW(set.addFibre(1, p, wrongCount), DataError);
    const float negative[] = {0.1f, -0.2f};
    EXPECT_THROW(set.addFibre(1, p, negative), DataError);
    EXPECT_EQ(set.fibreCount(), 1u) << "a refused fibre leaves the set as it was";
}

TEST(FibreSetTest, NonFinitePointsAreRefused) {
    FibreSet set;
    const glm::vec3 p[] = {{0, 0, 0}, {std::numeric_limits<float>::infinity(), 0, 0}};
    EXPECT_THROW(set.addFibre(0, p), DataError);
    EXPECT_EQ(set.vertexCount(), 0u);
}

} // namespace
} // namespace marion
