#include "GlTest.h"
#include "LayerTestHarness.h"

#include <marion/core/ResourceManager.h>
#include <marion/data/Mesh.h>
#include <marion/render/SurfaceRenderer.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>

namespace marion {
namespace {

class SurfaceRendererGLTest : public test::GLTest {
protected:
    ResourceManager resources{projectShaders()};
    const Mesh sphere = makeIcosphere(4, 2.0f); // radius 2 µm at the origin
    Camera camera() const {
        Camera c;
        c.eye = {0.0f, 0.0f, 10.0f};
        c.target = glm::vec3(0.0f);
        c.up = {0.0f, 1.0f, 0.0f};
        c.fovDeg = 30.0f;
        return c;
    }
    test::LayerRender render(const SurfaceStyle& style, Extent size = {128, 128}) {
        const FrameView view = makeReversedZFrameView(
            camera(), float(size.width) / float(size.height), glm::vec3(0.0f), 2.0f);
        return test::renderLayer(
            resources, size, view,
            [&](FrameGraph& graph, const LayerFrame& frame) {
                return SurfaceRenderer::addPasses(graph, frame, "ball", "ball-v1", sphere, style);
            },
            glm::vec3(1.0f)); // white background: dark contours show
    }
};

TEST_F(SurfaceRendererGLTest, DepthIsTheDistanceToTheFrontOfTheSurface) {
    SurfaceStyle style;
    style.contourWidthPx = 0.0f;
    const auto result = render(style);
    EXPECT_NEAR(result.depthAt(64, 64), 8.0f, 0.02f) << "eye at 10, sphere front at 2";
    EXPECT_FLOAT_EQ(result.depthAt(2, 2), EMPTY_DEPTH);
    EXPECT_FALSE(result.ran("ball.contour")) << "no contour width, no contour pass";
    EXPECT_TRUE(result.ran("ball.surface"));
}

TEST_F(SurfaceRendererGLTest, SilhouetteGetsADarkContour) {
    SurfaceStyle style;
    style.colour = glm::vec3(0.9f);
    style.fresnel = 0.0f;
    style.contourWidthPx = 2.0f;
    const auto result = render(style);
    ASSERT_TRUE(result.ran("ball.contour"));
    // Walk from the centre to the right until the background: the last
    // pixels of the ball are the contour, darker than the inside.
    int edge = 64;
    while (edge < 127 && result.depthAt(edge + 1, 64) < EMPTY_DEPTH) {
        ++edge;
    }
    const auto luminance = [&](int x) {
        const std::uint8_t* p = result.image.view().pixel(x, 64);
        return (p[0] + p[1] + p[2]) / 3.0;
    };
    EXPECT_LT(luminance(edge), 90.0) << "contour at x=" << edge;
    EXPECT_GT(luminance(64), 150.0) << "the inside is not outlined";
}

TEST_F(SurfaceRendererGLTest, FresnelMakesTheMiddleClearAndTheRimDense) {
    SurfaceStyle style;
    style.colour = glm::vec3(0.0f); // black surface over the white background
    style.fresnel = 2.5f;
    style.contourWidthPx = 0.0f;
    const auto result = render(style);
    const auto luminance = [&](int x) {
        const std::uint8_t* p = result.image.view().pixel(x, 64);
        return (p[0] + p[1] + p[2]) / 3.0;
    };
    int edge = 64;
    while (edge < 127 && result.depthAt(edge + 1, 64) < EMPTY_DEPTH) {
        ++edge;
    }
    EXPECT_GT(luminance(64), 200.0) << "the middle shows what lies behind";
    EXPECT_LT(luminance(edge - 1), luminance(64) - 60.0) << "the rim is dense";
}

} // namespace
} // namespace marion
