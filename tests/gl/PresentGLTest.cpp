// The present pass and the layer test harness: premultiplied colour over the
// background, sRGB out, depth read back upright.
#include "GlTest.h"
#include "LayerTestHarness.h"

#include <marion/gl/ResourceManager.h>

#include <gtest/gtest.h>

#include <cmath>

namespace marion {
namespace {

using PresentGLTest = test::GLTest;

double srgb(double linear) {
    return linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1.0 / 2.4) - 0.055;
}

TEST_F(PresentGLTest, PremultipliedColourGoesOverTheBackgroundAsSrgb) {
    ResourceManager resources(projectShaders());
    const Extent size{8, 4};
    std::vector<float> colour(8 * 4 * 4, 0.0f);
    std::vector<float> depth(8 * 4, EMPTY_DEPTH);
    for (int x = 0; x < 4; ++x) { // the left half of the top row: half-transparent red at 5 µm
        colour[static_cast<std::size_t>(x) * 4 + 0] = 0.5f;
        colour[static_cast<std::size_t>(x) * 4 + 3] = 0.5f;
        depth[static_cast<std::size_t>(x)] = 5.0f;
    }
    const auto render = test::renderLayer(
        resources, size, FrameView{},
        [&](FrameGraph& graph, const LayerFrame&) {
            const FrameResource c =
                test::addUploadPass(graph, "colour", {size, TextureFormat::RGBA16F}, colour);
            const FrameResource d =
                test::addUploadPass(graph, "depth", {size, TextureFormat::R32F}, depth);
            return LayerOutput{c, d};
        },
        glm::vec3(0.0f, 0.0f, 1.0f));
    const std::uint8_t* mixed = render.image.view().pixel(1, 0);
    EXPECT_NEAR(mixed[0], 255.0 * srgb(0.5), 1.5);
    EXPECT_NEAR(mixed[2], 255.0 * srgb(0.5), 1.5) << "half of the blue background shows";
    const std::uint8_t* background = render.image.view().pixel(6, 3);
    EXPECT_EQ(background[0], 0);
    EXPECT_EQ(background[2], 255);
    EXPECT_FLOAT_EQ(render.depthAt(2, 0), 5.0f) << "depth is read back with row 0 at the top";
    EXPECT_FLOAT_EQ(render.depthAt(2, 3), EMPTY_DEPTH);
    EXPECT_TRUE(render.ran("present"));
    EXPECT_EQ(render.passes.size(), 4u);
    // Timed, or -1 where the driver's timer is unusable (llvmpipe's first
    // query in a context); never garbage.
    int timed = 0;
    for (const auto& pass : render.passes) {
        EXPECT_TRUE(pass.gpuMs >= 0.0 || pass.gpuMs == -1.0)
            << pass.info.name << ": " << pass.gpuMs;
        EXPECT_LT(pass.gpuMs, 60000.0);
        timed += pass.gpuMs >= 0.0 ? 1 : 0;
    }
    EXPECT_GE(timed, 3);
}

} // namespace
} // namespace marion
