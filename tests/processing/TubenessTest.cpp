#include <marion/core/Error.h>
#include <marion/processing/ConnectedComponents.h>
#include <marion/processing/Gaussian.h>
#include <marion/processing/Skeleton.h>
#include <marion/processing/Threshold.h>
#include <marion/processing/Tubeness.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

namespace marion {
namespace {

constexpr glm::vec3 VOXEL(0.05f, 0.05f, 0.15f);

// A bright plate (z = 2.4 .. 2.7 µm, the whole field) with a tube of radius
// 0.2 µm through it along x, plus a blob of radius 0.8 µm off to one side:
// cell06's artefact in miniature.
Volume plateTubeBlob(bool noise = true) {
    const glm::ivec3 dims(120, 100, 34);
    Volume volume(dims, VoxelType::UInt8, VOXEL);
    std::uint64_t state = 7;
    for (int z = 0; z < dims.z; ++z) {
        for (int y = 0; y < dims.y; ++y) {
            for (int x = 0; x < dims.x; ++x) {
                const glm::vec3 p = glm::vec3(x, y, z) * VOXEL;
                float value = 10.0f;
                const float tube = std::hypot(p.y - 2.5f, (p.z - 2.55f) * 0.7f);
                if (tube < 0.2f && p.x > 0.5f && p.x < 5.5f) {
                    value = 200.0f;
                }
                if (p.z > 2.35f && p.z < 2.75f) {
                    value = std::max(value, 120.0f);
                }
                if (glm::distance(p, glm::vec3(3.0f, 1.0f, 1.2f)) < 0.8f) {
                    value = 180.0f;
                }
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                value += noise ? static_cast<float>(state % 21u) - 10.0f : 0.0f;
                volume.voxels<std::uint8_t>()[volume.index(x, y, z)] =
                    static_cast<std::uint8_t>(std::clamp(value, 0.0f, 255.0f));
            }
        }
    }
    return volume;
}

FibreSet centreLines(const Volume& volume, bool withTubeness) {
    const Volume field = gaussianBlur(volume, glm::vec3(0.06f));
    Volume mask = binarize(field, otsuThreshold(field));
    if (withTubeness) {
        const Volume t = tubeness(field, 0.1f, &mask);
        mask = keepTubes(mask, t, 0.1f, 0.2f, 12);
    }
    return traceSkeleton(skeletonize(mask), {.minSpurLengthUm = 0.3f});
}

// Length of the fibres' segments whose midpoints lie off the tube's axis.
double lengthOffTheTube(const FibreSet& fibres) {
    double off = 0.0;
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        const auto points = fibres.fibrePoints(f);
        for (std::size_t k = 1; k < points.size(); ++k) {
            const glm::vec3 mid = 0.5f * (points[k - 1] + points[k]);
            if (std::hypot(mid.y - 2.5f, mid.z - 2.55f) > 0.4f) {
                off += double(glm::distance(points[k - 1], points[k]));
            }
        }
    }
    return off;
}

TEST(TubenessTest, APlateWithATubeThroughItYieldsTheTubeAndNotThePlate) {
    const Volume volume = plateTubeBlob();
    const FibreSet without = centreLines(volume, false);
    const FibreSet with = centreLines(volume, true);
    // Without the filter the plate and the blob thin into long lines: the
    // premise of the test.
    ASSERT_GT(lengthOffTheTube(without), 2.0) << without.totalLength();
    // With it, what is left is the tube: about its 5 µm, nothing off it.
    EXPECT_LT(lengthOffTheTube(with), 0.5);
    EXPECT_GT(with.totalLength(), 3.5);
    EXPECT_LT(with.totalLength(), 6.0);
}

TEST(TubenessTest, LinesScoreHighPlatesAndBlobsLow) {
    // Without noise, so each point's value is the shape's alone.
    const Volume volume = plateTubeBlob(false);
    const Volume t = tubeness(gaussianBlur(volume, glm::vec3(0.06f)), 0.1f);
    const auto at = [&](glm::vec3 um) {
        const glm::ivec3 v(glm::round(um / VOXEL));
        return t.valueAt(v.x, v.y, v.z);
    };
    EXPECT_GT(at({1.5f, 2.5f, 2.55f}), 0.3f) << "on the tube's axis, away from the plate";
    EXPECT_LT(at({1.5f, 4.0f, 2.55f}), 0.05f) << "in the plate";
    EXPECT_LT(at({3.0f, 1.0f, 1.2f}), 0.05f) << "in the blob";
    for (const float v : t.voxels<float>()) {
        ASSERT_TRUE(std::isfinite(v) && v >= 0.0f && v <= 1.0f);
    }
}

TEST(TubenessTest, HardCasesStayFinite) {
    // A constant volume, a single voxel, one slice: no NaN, no line.
    for (const glm::ivec3 dims :
         {glm::ivec3(12, 12, 12), glm::ivec3(1, 1, 1), glm::ivec3(9, 7, 1)}) {
        Volume flat(dims, VoxelType::Float32, VOXEL);
        for (float& v : flat.voxels<float>()) {
            v = 5.0f;
        }
        const Volume t = tubeness(flat, 0.1f);
        for (const float v : t.voxels<float>()) {
            EXPECT_EQ(v, 0.0f);
        }
    }
    const Volume some({4, 4, 4}, VoxelType::UInt8);
    EXPECT_THROW((void)tubeness(some, 0.0f), DataError);
    EXPECT_THROW((void)tubeness(some, std::nanf("")), DataError);
    const Volume other({3, 3, 3}, VoxelType::UInt8);
    EXPECT_THROW((void)tubeness(some, 0.1f, &other), DataError);
    // No core anywhere: an empty mask, not a crash.
    const Volume none = keepTubes(some, tubeness(some, 0.1f), 0.5f, 0.2f);
    EXPECT_EQ(countNonZero(none), 0u);
}

} // namespace
} // namespace marion
