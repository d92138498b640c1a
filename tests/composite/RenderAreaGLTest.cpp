// A frame limited to its render area (the layers' footprints, grown by what
// the effects spread) gives the same pixels as the frame drawn whole: every
// layer lies inside its footprint, no pass reads outside the area, and the
// presenting pass fills the rest with the background. Between the two,
// every pooled texture and the output are filled with junk that reads as
// covered (a near depth, an opaque colour, a fibre), so a read or a pixel
// outside the area shows.
#include "GlTest.h"
#include "PixelCompare.h"
#include "SyntheticCell.h"

#include <marion/composite/LayerCompositor.h>
#include <marion/composite/Present.h>
#include <marion/composite/ScreenSpaceEffects.h>
#include <marion/gl/GlFrameGraphBackend.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/gl/ReversedZ.h>
#include <marion/render/MetaballRenderer.h>
#include <marion/render/SurfaceRenderer.h>
#include <marion/render/VolumeRenderer.h>

#include <gtest/gtest.h>

#include <cstdint>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace marion {
namespace {

enum class Effects { None, OcclusionAndFog, Everything };

struct Frame {
    Image image;
    PixelRect area; // whole frame when not limited
};

class RenderAreaGLTest : public test::GLTest {
protected:
    ResourceManager resources{projectShaders()};
    GlFrameGraphBackend backend{false};
    std::shared_ptr<const CellData> cell = test::makeTestCell(2);
    glm::vec3 background{0.105f, 0.118f, 0.149f};

    static Camera lookAt(glm::vec3 eye, glm::vec3 target) {
        Camera c;
        c.eye = eye;
        c.target = target;
        return c;
    }

    // Layers by name; none: all of them.
    std::set<std::string> shown;

    Frame render(const Camera& camera, Extent size, bool limit, Effects effects,
                 float haloPx = 0.0f) {
        resources.setOutputSize(size);
        const RenderTarget& target = resources.renderTarget(
            "test/area-output", {{TextureFormat::RGBA8}, std::nullopt, 1.0f});
        const Bounds bounds = cell->bounds();
        const FrameView view = makeReversedZFrameView(
            camera, float(size.width) / float(size.height), bounds.centre(), bounds.radius());
        FrameGraph graph;
        const LayerFrame frame{view, size, resources};
        std::vector<LayerOutput> layers;
        for (const CellLayer& layer : cell->layers) {
            if (!shown.empty() && shown.count(layer.name) == 0) {
                continue;
            }
            if (layer.kind == LayerKind::Surface) {
                SurfaceStyle style;
                style.opacity = layer.name == "membrane" ? 0.6f : 1.0f;
                style.fresnel = 2.0f;
                style.contourWidthPx = layer.name == "membrane" ? 1.5f : 3.0f;
                style.haloWidthPx = layer.name == "nucleus" ? haloPx : 0.0f;
                layers.push_back(SurfaceRenderer::addPasses(graph, frame, layer.name, layer.key,
                                                            *layer.mesh, style));
            } else if (layer.kind == LayerKind::Fibres) {
                FibreStyle style;
                style.blurRadiusPx = 10.0f;
                layers.push_back(MetaballRenderer::addPasses(graph, frame, layer.name, layer.key,
                                                             *layer.fibres, style));
            } else {
                VolumeStyle style;
                style.stepUm = 0.2f;
                layers.push_back(VolumeRenderer::addPasses(graph, frame, layer.name, layer.key,
                                                           *layer.volume, style));
            }
        }
        const LayerOutput composite = LayerCompositor::addPass(graph, resources, size, layers);
        if (limit) {
            graph.setRenderArea(composite.footprint);
        }
        const PresentTarget present{
            graph.importTexture("output", {size, TextureFormat::RGBA8}, target.colour(0).id()),
            background};
        const EffectFrame effectFrame{view, size, resources, camera.target};
        const FogSettings fog{0.4f, glm::vec3(0.2f, 0.3f, 0.5f)};
        switch (effects) {
        case Effects::None:
            addPresentPass(graph, resources, composite.colour, present);
            break;
        case Effects::OcclusionAndFog:
            (void)addAmbientOcclusion(graph, effectFrame, composite.colour, composite.depth, 0.8f,
                                      16, 4.0f, fog, present);
            break;
        case Effects::Everything: {
            const FrameResource occluded = addAmbientOcclusion(
                graph, effectFrame, composite.colour, composite.depth, 0.8f, 16, 4.0f, fog);
            (void)addDepthOfField(graph, effectFrame, occluded, composite.depth, 1.0f, 24, 0.0f,
                                  present);
            break;
        }
        }
        graph.compile();
        {
            const ReversedZScope reversed;
            graph.execute(backend);
        }
        backend.endFrame();
        return {readColour(target), graph.renderArea().value_or(PixelRect::of(size))};
    }

    // Junk in the output and in the pool: more textures of every kind a
    // frame uses than it holds at once, each cleared to a value that looks
    // like something: depth 30 µm lies among the cell's depths seen from
    // 30 µm away, so a tap there counts for the occlusion too.
    void fillWithJunk(Extent size) {
        const RenderTarget& target = resources.renderTarget(
            "test/area-output", {{TextureFormat::RGBA8}, std::nullopt, 1.0f});
        const std::uint8_t magenta[4] = {255, 0, 255, 255};
        glClearTexImage(target.colour(0).id(), 0, GL_RGBA, GL_UNSIGNED_BYTE, magenta);
        const float colour[4] = {0.8f, 0.1f, 0.7f, 0.9f};
        const float depth[2] = {30.0f, 0.5f}; // and a reversed-Z depth near the eye
        const float obscurance[2] = {0.7f, 30.0f};
        // Fibre id 1 (the first ring) facing the eye at depth 30 µm, arc 0.
        const std::uint32_t fibre[4] = {0u, 0x41f00000u, 1u, 0u};
        struct Kind {
            TextureFormat format;
            GLenum layout;
            GLenum type;
            const void* value;
        };
        const Kind kinds[] = {{TextureFormat::RGBA16F, GL_RGBA, GL_FLOAT, colour},
                              {TextureFormat::R32F, GL_RED, GL_FLOAT, depth},
                              {TextureFormat::RG32F, GL_RG, GL_FLOAT, obscurance},
                              {TextureFormat::RGBA32UI, GL_RGBA_INTEGER, GL_UNSIGNED_INT, fibre},
                              {TextureFormat::Depth32F, GL_DEPTH_COMPONENT, GL_FLOAT, &depth[1]}};
        for (const Kind& kind : kinds) {
            std::vector<std::uint32_t> textures;
            for (int i = 0; i < 12; ++i) {
                textures.push_back(backend.acquire({size, kind.format}));
                glClearTexImage(textures.back(), 0, kind.layout, kind.type, kind.value);
            }
            for (const std::uint32_t texture : textures) {
                backend.release(texture, {size, kind.format});
            }
        }
    }

    // The whole frame, then the limited one over junk.
    void expectSamePixels(const Camera& camera, Extent size, Effects effects, float haloPx,
                          const std::string& what) {
        const Frame whole = render(camera, size, false, effects, haloPx);
        fillWithJunk(size);
        const Frame limited = render(camera, size, true, effects, haloPx);
        EXPECT_EQ(test::differingPixels(whole.image, limited.image), 0u)
            << what << ": area " << limited.area.x << "," << limited.area.y << " "
            << limited.area.width << "x" << limited.area.height;
    }
};

TEST_F(RenderAreaGLTest, ACellFramedFromAfarCoversPartOfTheFrameAndKeepsItsPixels) {
    const Extent size{160, 96};
    const Camera far = lookAt({9.0f, 12.0f, 26.0f}, {0.0f, 0.0f, 0.0f});
    const Frame limited = render(far, size, true, Effects::None);
    EXPECT_LT(limited.area.width * limited.area.height, size.width * size.height / 2)
        << "the test must leave most of the frame outside the area";
    EXPECT_FALSE(limited.area.empty());
    for (const Effects effects : {Effects::None, Effects::OcclusionAndFog, Effects::Everything}) {
        expectSamePixels(far, size, effects, 0.0f, "effects " + std::to_string(int(effects)));
    }
    expectSamePixels(far, size, Effects::OcclusionAndFog, 6.0f, "nucleus halo");
}

TEST_F(RenderAreaGLTest, EachLayerKindAloneKeepsItsPixels) {
    // Alone, a layer's own footprint is the area's edge: what its passes
    // read and write beside its geometry (the fibres' blur, the surfaces'
    // contour taps and halo) must lie inside it.
    const Extent size{160, 96};
    const Camera far = lookAt({9.0f, 12.0f, 26.0f}, {0.0f, 0.0f, 0.0f});
    for (const char* name : {"mitochondria", "nucleus", "membrane", "dna"}) {
        shown = {name};
        expectSamePixels(far, size, Effects::OcclusionAndFog, 5.0f, name);
        expectSamePixels(far, size, Effects::Everything, 0.0f, name);
    }
}

TEST_F(RenderAreaGLTest, ACellPartlyOffTheFrameKeepsItsPixels) {
    const Camera offside = lookAt({4.0f, -3.0f, 14.0f}, {6.0f, 2.0f, 0.0f});
    expectSamePixels(offside, {128, 128}, Effects::Everything, 4.0f, "off to the side");
}

TEST_F(RenderAreaGLTest, AnEyeInsideTheCellDrawsTheWholeFrame) {
    const Camera inside = lookAt({0.0f, 0.0f, 3.5f}, {0.0f, 0.0f, -5.0f});
    const Extent size{96, 64};
    EXPECT_EQ(render(inside, size, true, Effects::None).area, PixelRect::of(size));
    expectSamePixels(inside, size, Effects::Everything, 0.0f, "inside");
}

TEST_F(RenderAreaGLTest, NothingToShowLeavesTheBackgroundOnly) {
    // Looking away from the cell: every footprint is empty, the area too.
    const Camera away = lookAt({0.0f, 0.0f, 30.0f}, {0.0f, 0.0f, 60.0f});
    const Extent size{64, 48};
    const Frame whole = render(away, size, false, Effects::OcclusionAndFog);
    fillWithJunk(size);
    const Frame limited = render(away, size, true, Effects::OcclusionAndFog);
    EXPECT_TRUE(limited.area.empty());
    EXPECT_EQ(test::differingPixels(whole.image, limited.image), 0u);
}

} // namespace
} // namespace marion
