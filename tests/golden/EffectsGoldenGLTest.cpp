// Golden images of the screen-space effects (paper §3.4) on one synthetic
// composite: a tilted checkerboard floor with a raised block on it, a near
// disk in front and background above the floor.
#include "GlTest.h"
#include "GoldenImage.h"
#include "LayerTestHarness.h"

#include <marion/composite/ScreenSpaceEffects.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/LayerPasses.h>

#include <glm/trigonometric.hpp>
#include <glm/vec4.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <vector>

namespace marion {
namespace {

using EffectsGoldenGLTest = test::GLTest;

constexpr int SIZE = 160;
constexpr float EYE_DISTANCE = 100.0f; // µm to the camera target, the default focus
constexpr float FOV_DEG = 40.0f;

struct Composite {
    std::vector<float> colour = std::vector<float>(std::size_t{SIZE} * SIZE * 4, 0.0f);
    std::vector<float> depth = std::vector<float>(std::size_t{SIZE} * SIZE, EMPTY_DEPTH);
    void set(int x, int y, glm::vec4 c, float d) {
        const auto i = static_cast<std::size_t>(y) * SIZE + static_cast<std::size_t>(x);
        std::copy_n(&c[0], 4, colour.data() + i * 4);
        depth[i] = d;
    }
};

FrameView cameraView() {
    Camera camera;
    camera.eye = {0.0f, 0.0f, EYE_DISTANCE};
    camera.fovDeg = FOV_DEG;
    return makeReversedZFrameView(camera, 1.0f, DepthRange{40.0f, 220.0f});
}

// The floor is the plane through the target tilted 50 degrees about x, with
// a 10 px checkerboard laid out in screen space; the block is a screen-space
// rectangle 5 µm above it; the disk (half transparent at its rim) sits at 60 µm.
Composite scene() {
    Composite composite;
    const float tanHalf = std::tan(glm::radians(FOV_DEG) * 0.5f);
    const float s = std::sin(glm::radians(50.0f));
    const float c = std::cos(glm::radians(50.0f));
    for (int y = 24; y < SIZE; ++y) {
        const float ndcY = 1.0f - 2.0f * (static_cast<float>(y) + 0.5f) / SIZE;
        const float floorDepth = EYE_DISTANCE * c / (c - s * ndcY * tanHalf);
        for (int x = 0; x < SIZE; ++x) {
            const bool light = ((x / 10) + (y / 10)) % 2 == 0;
            glm::vec4 colour =
                light ? glm::vec4(0.75f, 0.7f, 0.6f, 1.0f) : glm::vec4(0.35f, 0.4f, 0.5f, 1.0f);
            float depth = floorDepth;
            if (x >= 70 && x < 120 && y >= 60 && y < 100) {
                colour = {0.8f, 0.45f, 0.2f, 1.0f};
                depth -= 5.0f;
            }
            const float dx = static_cast<float>(x) - 40.0f;
            const float dy = static_cast<float>(y) - 120.0f;
            const float r = std::sqrt(dx * dx + dy * dy);
            if (r < 22.0f) {
                const float alpha = r < 18.0f ? 1.0f : 0.5f;
                const glm::vec4 disk{0.2f * alpha, 0.7f * alpha, 0.3f * alpha, alpha};
                colour = disk + (1.0f - alpha) * colour;
                depth = 60.0f;
            }
            composite.set(x, y, colour, depth);
        }
    }
    return composite;
}

using AddEffects =
    std::function<FrameResource(FrameGraph&, const EffectFrame&, FrameResource, FrameResource)>;

Image render(ResourceManager& resources, const AddEffects& add) {
    const Composite composite = scene();
    const Extent size{SIZE, SIZE};
    return test::renderLayer(resources, size, cameraView(),
                             [&](FrameGraph& graph, const LayerFrame& frame) {
                                 const FrameResource colour = test::addUploadPass(
                                     graph, "colour", {size, TextureFormat::RGBA16F},
                                     composite.colour);
                                 const FrameResource depth = test::addUploadPass(
                                     graph, "depth", {size, TextureFormat::R32F}, composite.depth);
                                 const EffectFrame effects{frame.view, frame.size, frame.resources,
                                                           glm::vec3(0.0f)};
                                 return LayerOutput{add(graph, effects, colour, depth), depth};
                             })
        .image;
}

FrameResource ambientOcclusion(FrameGraph& graph, const EffectFrame& frame, FrameResource colour,
                               FrameResource depth) {
    return addAmbientOcclusion(graph, frame, colour, depth, 1.0f, 16, 6.0f);
}
FrameResource fog(FrameGraph& graph, const EffectFrame& frame, FrameResource colour,
                  FrameResource depth) {
    return addFog(graph, frame, colour, depth, {0.5f, {0.75f, 0.8f, 0.9f}});
}
// Focused on the camera target (the floor's middle) by default.
FrameResource depthOfField(FrameGraph& graph, const EffectFrame& frame, FrameResource colour,
                           FrameResource depth, float focusUm = 0.0f) {
    return addDepthOfField(graph, frame, colour, depth, 1.0f, 32, focusUm);
}

TEST_F(EffectsGoldenGLTest, AmbientOcclusion) {
    ResourceManager resources(projectShaders());
    const Image image = render(resources, ambientOcclusion);
    EXPECT_TRUE(test::matchesGolden(image.view(), "effects-ao"));
}

TEST_F(EffectsGoldenGLTest, DepthOfField) {
    ResourceManager resources(projectShaders());
    // Focused on the near disk: the floor behind it blurs more with depth.
    const Image image = render(resources, [](FrameGraph& graph, const EffectFrame& frame,
                                             FrameResource colour, FrameResource depth) {
        return depthOfField(graph, frame, colour, depth, 60.0f);
    });
    EXPECT_TRUE(test::matchesGolden(image.view(), "effects-dof"));
}

TEST_F(EffectsGoldenGLTest, Fog) {
    ResourceManager resources(projectShaders());
    const Image image = render(resources, fog);
    EXPECT_TRUE(test::matchesGolden(image.view(), "effects-fog"));
}

TEST_F(EffectsGoldenGLTest, AllInTheRecommendedOrder) {
    ResourceManager resources(projectShaders());
    const Image image = render(resources, [](FrameGraph& graph, const EffectFrame& frame,
                                             FrameResource colour, FrameResource depth) {
        colour = ambientOcclusion(graph, frame, colour, depth);
        colour = fog(graph, frame, colour, depth);
        return depthOfField(graph, frame, colour, depth);
    });
    EXPECT_TRUE(test::matchesGolden(image.view(), "effects-all"));
}

} // namespace
} // namespace marion
