#include <marion/core/Error.h>
#include <marion/processing/Segmentation.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

namespace marion {
namespace {

// Two balls of radius r touching along x (centres 2r * overlap apart), 0.1 µm voxels.
Volume touchingBalls(float overlap = 0.8f) {
    const glm::ivec3 dims(80, 44, 44);
    Volume mask(dims, VoxelType::UInt8, glm::vec3(0.1f));
    const float r = 2.0f;
    const glm::vec3 a(4.0f - r * overlap, 2.2f, 2.2f), b(4.0f + r * overlap, 2.2f, 2.2f);
    for (int z = 0; z < dims.z; ++z) {
        for (int y = 0; y < dims.y; ++y) {
            for (int x = 0; x < dims.x; ++x) {
                const glm::vec3 p = glm::vec3(x, y, z) * 0.1f;
                if (glm::distance(p, a) <= r || glm::distance(p, b) <= r) {
                    mask.voxels<std::uint8_t>()[mask.index(x, y, z)] = 1;
                }
            }
        }
    }
    return mask;
}

Volume seedsAt(const Volume& like, std::initializer_list<glm::ivec3> points) {
    Volume seeds(like.dims(), VoxelType::UInt8, like.voxelSizeUm());
    for (const glm::ivec3& p : points) {
        for (int dz = -1; dz <= 1; ++dz) {
            for (int dy = -1; dy <= 1; ++dy) {
                for (int dx = -1; dx <= 1; ++dx) {
                    seeds.voxels<std::uint8_t>()[seeds.index(p.x + dx, p.y + dy, p.z + dz)] = 1;
                }
            }
        }
    }
    return seeds;
}

TEST(SegmentationTest, TwoSeedsSplitTouchingBallsAlongThePlaneBetweenThem) {
    const Volume mask = touchingBalls();
    const Volume seeds = seedsAt(mask, {{24, 22, 22}, {56, 22, 22}});
    for (const WatershedField field : {WatershedField::Distance, WatershedField::Intensity}) {
        const ComponentLabels regions = seededWatershed(mask, seeds, field, &mask);
        ASSERT_EQ(regions.count(), 2u);
        std::size_t wrongSide = 0;
        std::size_t onMask = 0;
        const glm::ivec3 d = mask.dims();
        for (int z = 0; z < d.z; ++z) {
            for (int y = 0; y < d.y; ++y) {
                for (int x = 0; x < d.x; ++x) {
                    const std::uint32_t l = regions.labels[mask.index(x, y, z)];
                    EXPECT_EQ(l != 0, mask.valueAt(x, y, z) != 0.0f);
                    if (l == 0) {
                        continue;
                    }
                    ++onMask;
                    // The plane x = 40 (4.0 µm) halves the pair; a voxel
                    // more than one away from it on the other side is wrong.
                    wrongSide += (l == 1 && x > 41) || (l == 2 && x < 39) ? 1 : 0;
                }
            }
        }
        EXPECT_EQ(wrongSide, 0u) << "field " << int(field);
        EXPECT_EQ(regions.sizes[1] + regions.sizes[2], onMask);
        EXPECT_NEAR(double(regions.sizes[1]) / double(regions.sizes[2]), 1.0, 0.05);
    }
}

TEST(SegmentationTest, TouchingObjectsOfALabelVolumeAreSeedsOfTheirOwn) {
    const Volume mask = touchingBalls();
    // Two nuclei that touch (labels 40 and 7, a box each side of x = 40):
    // as a mask they are one component and one seed; as labels, two.
    Volume nuclei(mask.dims(), VoxelType::UInt16, mask.voxelSizeUm());
    for (int z = 18; z <= 26; ++z) {
        for (int y = 18; y <= 26; ++y) {
            for (int x = 20; x <= 60; ++x) {
                nuclei.voxels<std::uint16_t>()[nuclei.index(x, y, z)] = x < 40 ? 40 : 7;
            }
        }
    }
    EXPECT_EQ(seededWatershed(mask, nuclei, WatershedField::Distance).count(), 1u);
    const ComponentLabels markers = instanceLabels(nuclei, mask);
    ASSERT_EQ(markers.count(), 2u);
    // Numbered by value: 7 (the box right of the plane) is 1.
    EXPECT_EQ(markers.labels[mask.index(50, 22, 22)], 1u);
    EXPECT_EQ(markers.labels[mask.index(30, 22, 22)], 2u);
    EXPECT_EQ(markers.sizes[1], std::size_t{21 * 9 * 9});
    const ComponentLabels regions = seededWatershed(mask, markers, WatershedField::Distance);
    ASSERT_EQ(regions.count(), 2u);
    EXPECT_NEAR(double(regions.sizes[1]) / double(regions.sizes[2]), 1.0, 0.05);

    // Labels on a coarser grid, read at the mask's voxel centres.
    Volume coarse(mask.dims() / 2, VoxelType::Float32, mask.voxelSizeUm() * 2.0f);
    coarse.voxels<float>()[coarse.index(12, 11, 11)] = 3.0f;
    coarse.voxels<float>()[coarse.index(28, 11, 11)] = std::nanf(""); // not an object
    const ComponentLabels sampled = instanceLabels(coarse, mask);
    ASSERT_EQ(sampled.count(), 1u);
    // One coarse voxel covers 2 x 2 x 2 fine ones, up to 3 x 3 x 3 with the
    // ties of voxel centres half-way between.
    EXPECT_GE(sampled.sizes[1], 8u);
    EXPECT_LE(sampled.sizes[1], 27u);
    EXPECT_EQ(sampled.labels[mask.index(24, 22, 22)], 1u);

    // Markers for another grid are an error.
    EXPECT_THROW(
        (void)seededWatershed(mask, instanceLabels(coarse, coarse), WatershedField::Distance),
        DataError);
}

TEST(SegmentationTest, OneSeedGivesOneRegionAndUnseededComponentsTheirOwn) {
    const Volume mask = touchingBalls();
    const ComponentLabels one =
        seededWatershed(mask, seedsAt(mask, {{24, 22, 22}}), WatershedField::Distance);
    ASSERT_EQ(one.count(), 1u);
    // A second, separate blob no seed reaches: a region of its own, after.
    Volume two = mask;
    for (int z = 2; z < 6; ++z) {
        for (int y = 2; y < 6; ++y) {
            for (int x = 2; x < 6; ++x) {
                two.voxels<std::uint8_t>()[two.index(x, y, z)] = 1;
            }
        }
    }
    const ComponentLabels regions =
        seededWatershed(two, seedsAt(two, {{24, 22, 22}}), WatershedField::Distance);
    ASSERT_EQ(regions.count(), 2u);
    EXPECT_EQ(regions.sizes[2], 64u);
    EXPECT_EQ(regions.labels[two.index(3, 3, 3)], 2u);
}

TEST(SegmentationTest, ASeedOutsideTheMaskIsAnError) {
    const Volume mask = touchingBalls();
    const Volume outside = seedsAt(mask, {{24, 22, 22}, {4, 4, 40}});
    try {
        (void)seededWatershed(mask, outside, WatershedField::Distance);
        FAIL() << "a seed outside the mask was accepted";
    } catch (const DataError& error) {
        EXPECT_NE(std::string(error.what()).find("outside the mask"), std::string::npos)
            << error.what();
    }
    EXPECT_THROW(
        (void)seededWatershed(mask, Volume({3, 3, 3}, VoxelType::UInt8), WatershedField::Distance),
        DataError);
    EXPECT_THROW((void)seededWatershed(mask, outside, WatershedField::Intensity, nullptr),
                 DataError);
}

TEST(SegmentationTest, PickingRegions) {
    const Volume mask = touchingBalls(0.7f);
    const ComponentLabels regions = seededWatershed(
        mask, seedsAt(mask, {{26, 22, 22}, {54, 22, 22}}), WatershedField::Distance);
    ASSERT_EQ(regions.count(), 2u);
    // The point inside the right ball, and one in the background beside it.
    EXPECT_EQ(pickRegion(regions, mask, SelectMode::Containing, {5.5f, 2.2f, 2.2f}), 2u);
    EXPECT_EQ(pickRegion(regions, mask, SelectMode::Containing, {7.9f, 0.1f, 2.2f}), 2u);
    EXPECT_EQ(pickRegion(regions, mask, SelectMode::Containing, {0.2f, 2.2f, 2.2f}), 1u);
    EXPECT_EQ(pickRegion(regions, mask, SelectMode::Containing, {100.0f, 2.2f, 2.2f}), 2u);
    const auto largest = pickRegion(regions, mask, SelectMode::Largest);
    ASSERT_TRUE(largest);
    EXPECT_EQ(regions.sizes[*largest], std::max(regions.sizes[1], regions.sizes[2]));
    EXPECT_FALSE(pickRegion(ComponentLabels{}, mask, SelectMode::Largest));

    // Kept together, the two regions stay apart by a one-voxel gap.
    const Volume both = allRegionsMask(regions, mask);
    EXPECT_EQ(labelComponents(both, Connectivity::Face6).count(), 2u);
    const Volume right = regionMask(regions, mask, 2);
    EXPECT_EQ(right.valueAt(60, 22, 22), 1.0f);
    EXPECT_EQ(right.valueAt(20, 22, 22), 0.0f);
}

TEST(SegmentationTest, LabelMasksTakeExactlyTheirVoxels) {
    Volume labels({4, 4, 2}, VoxelType::UInt16, glm::vec3(1.0f));
    labels.voxels<std::uint16_t>()[3] = 7;
    labels.voxels<std::uint16_t>()[9] = 7;
    labels.voxels<std::uint16_t>()[10] = 8;
    std::size_t count = 0;
    const Volume seven = labelMask(labels, 7, &count);
    EXPECT_EQ(count, 2u);
    EXPECT_EQ(seven.valueAt(3, 0, 0), 1.0f);
    EXPECT_EQ(seven.valueAt(2, 2, 0), 0.0f);
    (void)labelMask(labels, 9, &count);
    EXPECT_EQ(count, 0u);
}

} // namespace
} // namespace marion
