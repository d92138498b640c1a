#include <marion/core/Error.h>
#include <marion/processing/Resample.h>

#include <gtest/gtest.h>

namespace marion {
namespace {

TEST(ResampleTest, LinearFieldsAreReproducedOnTheNewGrid) {
    // f = x + 2y + 3z in µm on anisotropic voxels; trilinear keeps it exact.
    Volume volume({30, 20, 8}, VoxelType::Float32, {0.054f, 0.054f, 0.29f}, {1.0f, 2.0f, 3.0f});
    auto& voxels = volume.voxels<float>();
    for (int z = 0; z < 8; ++z) {
        for (int y = 0; y < 20; ++y) {
            for (int x = 0; x < 30; ++x) {
                voxels[volume.index(x, y, z)] =
                    0.054f * float(x) + 2 * 0.054f * float(y) + 3 * 0.29f * float(z);
            }
        }
    }
    const Volume out = resampleVolume(volume, glm::vec3(0.1f));
    EXPECT_EQ(out.voxelSizeUm(), glm::vec3(0.1f));
    EXPECT_EQ(out.originUm(), volume.originUm());
    EXPECT_EQ(out.dims(), glm::ivec3(16, 11, 21))
        << "new centres span the old first-to-last extent";
    for (int z = 0; z < out.dims().z; ++z) {
        for (int y = 0; y < out.dims().y; ++y) {
            for (int x = 0; x < out.dims().x; ++x) {
                ASSERT_NEAR(out.valueAt(x, y, z),
                            0.1f * float(x) + 0.2f * float(y) + 0.3f * float(z), 1e-4f);
            }
        }
    }
}

TEST(ResampleTest, ConstantsStayConstantAndTypesBecomeFloat) {
    Volume volume({7, 7, 7}, VoxelType::UInt16);
    for (auto& v : volume.voxels<std::uint16_t>()) {
        v = 65535;
    }
    const Volume out = resampleVolume(volume, glm::vec3(0.37f));
    EXPECT_EQ(out.type(), VoxelType::Float32);
    for (const float v : out.voxels<float>()) {
        ASSERT_EQ(v, 65535.0f);
    }
}

TEST(ResampleTest, DegenerateGridsAndBadSizes) {
    const Volume thin({5, 5, 1}, VoxelType::UInt8);
    EXPECT_EQ(resampleVolume(thin, glm::vec3(2.0f)).dims(), glm::ivec3(3, 3, 1));
    EXPECT_THROW((void)resampleVolume(thin, {0.0f, 1.0f, 1.0f}), DataError);
    EXPECT_THROW((void)resampleVolume(thin, glm::vec3(1e-9f)), DataError);
}

} // namespace
} // namespace marion
