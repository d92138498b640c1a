#include <marion/core/Error.h>
#include <marion/render/Camera.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace marion {
namespace {

TEST(CameraTest, DefaultCameraIsValid) {
    EXPECT_NO_THROW(Camera{}.validate());
}

TEST(CameraTest, RejectsDegenerateCameras) {
    Camera same;
    same.eye = same.target;
    EXPECT_THROW(same.validate(), ConfigError);

    Camera parallel;
    parallel.up = parallel.target - parallel.eye;
    EXPECT_THROW(parallel.validate(), ConfigError);

    Camera zeroUp;
    zeroUp.up = glm::vec3(0.0f);
    EXPECT_THROW(zeroUp.validate(), ConfigError);

    Camera nan;
    nan.eye.x = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(nan.validate(), ConfigError);

    Camera wide;
    wide.fovDeg = 179.5f;
    EXPECT_THROW(wide.validate(), ConfigError);
    wide.fovDeg = 0.5f;
    EXPECT_THROW(wide.validate(), ConfigError);
}

TEST(CameraTest, ViewMapsTargetOntoNegativeZ) {
    Camera camera;
    camera.eye = {3.0f, 1.0f, 2.0f};
    camera.target = {0.0f, 0.5f, -1.0f};
    const glm::vec4 target = camera.view() * glm::vec4(camera.target, 1.0f);
    EXPECT_NEAR(target.x, 0.0f, 1e-5f);
    EXPECT_NEAR(target.y, 0.0f, 1e-5f);
    EXPECT_LT(target.z, 0.0f);
}

TEST(CameraTest, DepthRangeHoldsTheSphere) {
    Camera camera;
    camera.eye = {0.0f, 0.0f, 5.0f};
    const DepthRange range = fitDepthRange(camera, glm::vec3(0.0f), 1.0f);
    EXPECT_LE(range.nearPlane, 4.0f);
    EXPECT_GE(range.farPlane, 6.0f);
    EXPECT_GT(range.nearPlane, 0.0f);
}

TEST(CameraTest, DepthRangeStaysPositiveWithTheEyeInsideOrBeyond) {
    // Hard cases: eye at the centre, eye inside, sphere behind the eye.
    for (const float z : {0.0f, 0.5f, -5.0f}) {
        Camera camera;
        camera.eye = {0.0f, 0.0f, z};
        camera.target = {0.0f, 0.0f, z - 1.0f};
        const DepthRange range = fitDepthRange(camera, glm::vec3(0.0f), 1.0f);
        EXPECT_GT(range.nearPlane, 0.0f) << "eye z " << z;
        EXPECT_GT(range.farPlane, range.nearPlane) << "eye z " << z;
        EXPECT_LE(range.farPlane / range.nearPlane, 1.0e4f * 1.0001f) << "eye z " << z;
        const glm::mat4 projection = camera.projection(1.0f, range.nearPlane, range.farPlane);
        for (int i = 0; i < 4; ++i) {
            for (int j = 0; j < 4; ++j) {
                EXPECT_TRUE(std::isfinite(projection[i][j]));
            }
        }
    }
}

} // namespace
} // namespace marion
