// Properties of the first frame that cannot hold by accident.
#include "GlTest.h"
#include "TestSupport.h"

#include <marion/core/Error.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scene/SphereScene.h>

#include <gtest/gtest.h>

#include <cstring>

namespace marion {
namespace {

class SphereSceneGLTest : public test::GLTest {
protected:
    ResourceManager resources{projectShaders()};
    SphereScene scene{resources, 4};

    Image render(Extent size, const Camera& camera = SphereScene::defaultCamera()) {
        return readColour(scene.render({size, camera}));
    }
};

TEST_F(SphereSceneGLTest, SphereIsCentredRoundAndLitFromTheUpperLeft) {
    const Image image = render({400, 300});
    const ImageView view = image.view();
    const std::uint8_t* background = view.pixel(2, 2);
    const auto isSphere = [&](int x, int y) {
        const std::uint8_t* p = view.pixel(x, y);
        return std::abs(p[0] - background[0]) + std::abs(p[1] - background[1]) +
                   std::abs(p[2] - background[2]) >
               30;
    };
    // Extent along the middle row and column: a circle of ~2/3 frame height.
    int left = 400, right = -1, top = 300, bottom = -1;
    for (int x = 0; x < 400; ++x) {
        if (isSphere(x, 150)) {
            left = std::min(left, x);
            right = std::max(right, x);
        }
    }
    for (int y = 0; y < 300; ++y) {
        if (isSphere(200, y)) {
            top = std::min(top, y);
            bottom = std::max(bottom, y);
        }
    }
    const int width = right - left + 1;
    const int height = bottom - top + 1;
    EXPECT_NEAR(width, 200, 6);
    EXPECT_NEAR(height, 200, 6);
    EXPECT_NEAR((left + right) / 2.0, 199.5, 2.0);
    EXPECT_NEAR((top + bottom) / 2.0, 149.5, 2.0);

    // The key light sits upper left: that quadrant is brighter than the
    // lower right. This also fails if the image came out upside down.
    const double upperLeft = test::meanLuminance(view, 150, 100, 200, 150);
    const double lowerRight = test::meanLuminance(view, 200, 150, 250, 200);
    EXPECT_GT(upperLeft, lowerRight + 20.0);
    const double upperHalf = test::meanLuminance(view, 160, 70, 240, 150);
    const double lowerHalf = test::meanLuminance(view, 160, 150, 240, 230);
    EXPECT_GT(upperHalf, lowerHalf) << "the image is upside down";
}

TEST_F(SphereSceneGLTest, TheSameRequestGivesTheSameBytes) {
    const Image a = render({160, 90});
    const Image b = render({160, 90});
    EXPECT_TRUE(std::equal(a.bytes().begin(), a.bytes().end(), b.bytes().begin()));
}

TEST_F(SphereSceneGLTest, OutputSizeChangesBetweenFrames) {
    EXPECT_EQ(render({64, 48}).width(), 64);
    const Image big = render({300, 200});
    EXPECT_EQ(big.width(), 300);
    EXPECT_EQ(big.height(), 200);
    EXPECT_EQ(render({64, 48}).height(), 48);
}

TEST_F(SphereSceneGLTest, CameraInsideTheSphereStaysFinite) {
    // A hard case: the eye inside the sphere sees only back faces, which are
    // culled; the frame is plain background and nothing fails.
    Camera inside;
    inside.eye = {0.0f, 0.0f, 0.2f};
    inside.target = {0.0f, 0.0f, -1.0f};
    const Image image = render({64, 64}, inside);
    const std::uint8_t* first = image.view().pixel(0, 0);
    for (int y = 0; y < 64; ++y) {
        for (int x = 0; x < 64; ++x) {
            ASSERT_EQ(std::memcmp(image.view().pixel(x, y), first, 4), 0);
        }
    }
}

TEST_F(SphereSceneGLTest, BadRequestsAreConfigErrors) {
    EXPECT_THROW((void)scene.render({{0, 10}, SphereScene::defaultCamera()}), ConfigError);
    EXPECT_THROW((void)scene.render({{10, 100000}, SphereScene::defaultCamera()}), ConfigError);
    Camera broken = SphereScene::defaultCamera();
    broken.target = broken.eye;
    EXPECT_THROW((void)scene.render({{10, 10}, broken}), ConfigError);
    EXPECT_THROW(SphereScene(resources, 9), ConfigError);
    // The scene still renders after refusing requests.
    EXPECT_EQ(render({32, 32}).width(), 32);
}

} // namespace
} // namespace marion
