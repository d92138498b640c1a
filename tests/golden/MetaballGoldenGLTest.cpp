// Golden images of a fibre layer (paper §5.2, Fig. 8-9): a few mitochondria-
// like fibres, one of them branched (two polylines sharing an id), one
// passing behind another, with per-vertex radii; with the trilateral normal
// blur and without it.
#include "GlTest.h"
#include "GoldenImage.h"
#include "LayerTestHarness.h"

#include <marion/data/FibreSet.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/Camera.h>
#include <marion/render/MetaballRenderer.h>

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace marion {
namespace {

using MetaballGoldenGLTest = test::GLTest;

// Polyline from `from` along a gentle wave, vertices 0.06 µm apart.
void addWave(FibreSet& set, std::uint32_t id, glm::vec3 from, glm::vec3 direction, float length,
             float phase, float radius) {
    std::vector<glm::vec3> points;
    std::vector<float> radii;
    const glm::vec3 side{-direction.y, direction.x, 0.0f};
    const int count = static_cast<int>(length / 0.06f);
    for (int i = 0; i <= count; ++i) {
        const float t = static_cast<float>(i) * 0.06f;
        points.push_back(from + direction * t + side * (0.25f * std::sin(2.2f * t + phase)) +
                         glm::vec3(0.0f, 0.0f, 0.3f * std::cos(1.3f * t + phase)));
        // Swollen in the middle, thinner at the tips, as mitochondria are.
        const float along = t / length;
        radii.push_back(radius * (0.7f + 0.5f * std::sin(3.14159f * along)));
    }
    set.addFibre(id, points, radii);
}

FibreSet goldenFibres() {
    FibreSet set;
    addWave(set, 1, {-1.8f, 1.1f, 0.0f}, {1.0f, 0.0f, 0.0f}, 3.4f, 0.0f, 0.17f);
    addWave(set, 2, {-1.6f, 0.2f, 0.4f}, {0.96f, -0.28f, 0.0f}, 3.0f, 1.7f, 0.2f);
    addWave(set, 3, {-1.4f, -1.5f, -0.6f}, {0.8f, 0.6f, 0.0f}, 3.2f, 3.1f, 0.16f);
    // A branch of fibre 2: same id, leaving it near its middle.
    addWave(set, 2, {-0.2f, -0.2f, 0.4f}, {0.2f, -0.98f, 0.0f}, 1.4f, 0.5f, 0.15f);
    addWave(set, 4, {0.6f, 1.6f, -0.3f}, {0.3f, -0.95f, 0.0f}, 2.2f, 2.2f, 0.14f);
    return set;
}

test::LayerRender renderGolden(ResourceManager& resources, float blurRadiusPx) {
    const Extent size{256, 256};
    const Camera camera{{0.4f, -0.6f, 7.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 35.0f};
    const FrameView view = makeReversedZFrameView(camera, 1.0f, DepthRange{1.0f, 20.0f});
    FibreStyle style;
    style.blurRadiusPx = blurRadiusPx;
    const FibreSet fibres = goldenFibres();
    return test::renderLayer(resources, size, view,
                             [&](FrameGraph& graph, const LayerFrame& frame) {
                                 return MetaballRenderer::addPasses(graph, frame, "mitochondria",
                                                                    "golden", fibres, style);
                             });
}

TEST_F(MetaballGoldenGLTest, FibresWithBlur) {
    ResourceManager resources(projectShaders());
    const auto render = renderGolden(resources, 6.0f);
    EXPECT_TRUE(render.ran("mitochondria.blur.horizontal"));
    EXPECT_TRUE(render.ran("mitochondria.blur.vertical+shading"));
    EXPECT_TRUE(test::matchesGolden(render.image.view(), "metaballs-blur"));
}

TEST_F(MetaballGoldenGLTest, FibresWithoutBlur) {
    ResourceManager resources(projectShaders());
    const auto render = renderGolden(resources, 0.0f);
    EXPECT_FALSE(render.ran("mitochondria.blur.horizontal"));
    EXPECT_TRUE(render.ran("mitochondria.shading"));
    EXPECT_TRUE(test::matchesGolden(render.image.view(), "metaballs-raw"));
}

} // namespace
} // namespace marion
