#include <marion/processing/ConnectedComponents.h>
#include <marion/processing/Skeleton.h>
#include <marion/processing/Threshold.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

namespace marion {
namespace {

Volume shape(glm::ivec3 dims, const std::function<bool(glm::vec3)>& inside,
             glm::vec3 voxel = glm::vec3(1.0f)) {
    Volume mask(dims, VoxelType::UInt8, voxel);
    auto& voxels = mask.voxels<std::uint8_t>();
    for (int z = 0; z < dims.z; ++z) {
        for (int y = 0; y < dims.y; ++y) {
            for (int x = 0; x < dims.x; ++x) {
                voxels[mask.index(x, y, z)] = inside(glm::vec3(x, y, z)) ? 1 : 0;
            }
        }
    }
    return mask;
}

// Distance from p to the segment ab.
float toSegment(glm::vec3 p, glm::vec3 a, glm::vec3 b) {
    const float t = std::clamp(glm::dot(p - a, b - a) / glm::dot(b - a, b - a), 0.0f, 1.0f);
    return glm::length(p - (a + t * (b - a)));
}

TEST(SkeletonTest, CylinderThinsToItsAxis) {
    const Volume mask = shape({40, 13, 13}, [](glm::vec3 p) {
        return p.x >= 4 && p.x <= 35 && std::hypot(p.y - 6, p.z - 6) <= 3.2f;
    });
    const Volume skeleton = skeletonize(mask);
    const FibreSet fibres = traceSkeleton(skeleton);
    ASSERT_EQ(fibres.fibreCount(), 1u);
    EXPECT_GT(fibres.totalLength(), 22.0) << "a curve end shrinks by at most about a radius";
    EXPECT_LT(fibres.totalLength(), 33.0);
    for (const glm::vec3& p : fibres.points()) {
        EXPECT_LE(toSegment(p, {4, 6, 6}, {35, 6, 6}), 1.01f) << p.x << " " << p.y << " " << p.z;
    }
    EXPECT_EQ(labelComponents(skeleton, Connectivity::Full26).count(), 1u);
}

TEST(SkeletonTest, RingThinsToAClosedLoop) {
    const double big = 10.0;
    const Volume mask = shape({30, 30, 9}, [big](glm::vec3 p) {
        const float r = std::hypot(p.x - 14.5f, p.y - 14.5f);
        return std::hypot(double(r) - big, double(p.z) - 4.0) <= 2.2;
    });
    const FibreSet fibres = traceSkeleton(skeletonize(mask));
    ASSERT_EQ(fibres.fibreCount(), 1u);
    const auto points = fibres.fibrePoints(0);
    EXPECT_EQ(points.front(), points.back()) << "a loop closes on itself";
    EXPECT_NEAR(fibres.totalLength(), 2.0 * M_PI * big, 0.12 * 2.0 * M_PI * big);
}

TEST(SkeletonTest, ABranchedOrganelleKeepsOneIdAcrossItsBranches) {
    // A T: a bar along x and a stem along y from its middle; and a separate bar.
    const Volume mask = shape({44, 30, 7}, [](glm::vec3 p) {
        const bool bar = p.x >= 3 && p.x <= 33 && std::hypot(p.y - 5, p.z - 3) <= 1.6f;
        const bool stem = p.y >= 5 && p.y <= 26 && std::hypot(p.x - 18, p.z - 3) <= 1.6f;
        const bool other =
            p.x >= 38 && p.x <= 41 && p.y >= 10 && p.y <= 25 && std::abs(p.z - 3) <= 1;
        return bar || stem || other;
    });
    const FibreSet fibres = traceSkeleton(skeletonize(mask), {.minSpurLengthUm = 2.5f});
    std::map<std::uint32_t, int> branchesPerId;
    for (const FibreRange& fibre : fibres.fibres()) {
        ++branchesPerId[fibre.id];
    }
    ASSERT_EQ(branchesPerId.size(), 2u) << "two organelles";
    const int tBranches = std::max(branchesPerId.begin()->second, branchesPerId.rbegin()->second);
    EXPECT_EQ(tBranches, 3) << "the T has three branches from one junction";
}

TEST(SkeletonTest, TopologyIsPreserved) {
    // A hollow ball: the cavity cannot close, so the skeleton stays a closed
    // surface around it, whatever else is thinned away.
    const Volume shell = shape({21, 21, 21}, [](glm::vec3 p) {
        const float r = glm::length(p - glm::vec3(10.0f));
        return r <= 8.5f && r >= 4.0f;
    });
    const Volume skeleton = skeletonize(shell);
    EXPECT_LT(countNonZero(skeleton), countNonZero(shell));
    EXPECT_EQ(labelComponents(skeleton, Connectivity::Full26).count(), 1u);
    // Background components (6-connected): outside and the cavity.
    Volume background(skeleton.dims(), VoxelType::UInt8);
    for (std::size_t i = 0; i < skeleton.voxelCount(); ++i) {
        background.voxels<std::uint8_t>()[i] = skeleton.voxels<std::uint8_t>()[i] == 0 ? 1 : 0;
    }
    EXPECT_EQ(labelComponents(background, Connectivity::Face6).count(), 2u);
}

TEST(SkeletonTest, DegenerateMasks) {
    const Volume empty({5, 5, 5}, VoxelType::UInt8);
    EXPECT_EQ(countNonZero(skeletonize(empty)), 0u);
    EXPECT_EQ(traceSkeleton(skeletonize(empty)).fibreCount(), 0u);

    Volume one({5, 5, 5}, VoxelType::UInt8, {0.5f, 0.5f, 2.0f}, {10.0f, 0.0f, 0.0f});
    one.voxels<std::uint8_t>()[one.index(2, 3, 4)] = 1;
    const Volume kept = skeletonize(one);
    EXPECT_EQ(countNonZero(kept), 1u) << "a one-voxel mask is its own skeleton";
    const FibreSet point = traceSkeleton(kept);
    ASSERT_EQ(point.fibreCount(), 1u);
    EXPECT_EQ(point.vertexCount(), 1u);
    EXPECT_EQ(point.points()[0], glm::vec3(11.0f, 1.5f, 8.0f)) << "positions are in µm";

    Volume full({6, 6, 6}, VoxelType::UInt8); // touches every border
    for (auto& v : full.voxels<std::uint8_t>()) {
        v = 1;
    }
    const Volume thinned = skeletonize(full);
    EXPECT_GE(countNonZero(thinned), 1u);
    EXPECT_EQ(labelComponents(thinned, Connectivity::Full26).count(), 1u);
}

TEST(SkeletonTest, AnisotropicVoxelsGiveLengthsInMicrometres) {
    // A bar 30 voxels along z with 0.29 µm slices: about 8.7 µm long.
    const Volume mask = shape(
        {9, 9, 36},
        [](glm::vec3 p) { return p.z >= 3 && p.z <= 32 && std::hypot(p.x - 4, p.y - 4) <= 1.5f; },
        {0.054f, 0.054f, 0.29f});
    const FibreSet fibres = traceSkeleton(skeletonize(mask));
    ASSERT_EQ(fibres.fibreCount(), 1u);
    EXPECT_NEAR(fibres.totalLength(), 29 * 0.29, 4 * 0.29);
}

} // namespace
} // namespace marion
