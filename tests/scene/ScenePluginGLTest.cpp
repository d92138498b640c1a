// The cell's render scene loaded as a plugin renders what the same code
// linked in renders, pixel for pixel; its second build renders differently;
// and renderers of both builds live in one context side by side, as they do
// for a moment during a server's hot reload.
#include "GlTest.h"
#include "PixelCompare.h"
#include "SyntheticCell.h"

#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scene/ScenePlugin.h>
#include <marion/scenes/CellScene.h>

#include <gtest/gtest.h>

#include <filesystem>

namespace marion {
namespace {

std::shared_ptr<const CellData> cell() {
    auto data = std::make_shared<CellData>();
    data->name = "test";
    CellLayer membrane;
    membrane.name = "membrane";
    membrane.kind = LayerKind::Surface;
    membrane.mesh = test::ball(glm::vec3(0.0f), 5.0f);
    membrane.key = "membrane-v1";
    data->layers.push_back(std::move(membrane));
    return data;
}

class ScenePluginGLTest : public test::GLTest {
protected:
    static Image render(SceneRenderer& renderer) {
        const Extent size{96, 64};
        return readColour(
            renderer.render({size, renderer.framingCamera(40.0f, 1.5f)}, renderer.defaults()));
    }
    static std::shared_ptr<const RenderScene> load(const std::filesystem::path& file) {
        return ScenePlugin::load(file)->renderScene();
    }
};

TEST_F(ScenePluginGLTest, ThePluginRendersWhatTheLinkedSceneRenders) {
    const auto data = cell();
    ResourceManager linkedResources{projectShaders()};
    CellScene linked(linkedResources, data);
    ResourceManager pluginResources{projectShaders()};
    const auto plugin = load(std::filesystem::path(MARION_TEST_SCENE_DIR) / "marion-cell-render.so")
                            ->createRenderer(pluginResources, data);
    EXPECT_EQ(test::differingPixels(render(linked), render(*plugin)), 0u);
}

TEST_F(ScenePluginGLTest, TwoBuildsRenderSideBySideInOneContext) {
    const auto data = cell();
    ResourceManager firstResources{projectShaders()};
    ResourceManager secondResources{projectShaders()};
    const auto first = load(std::filesystem::path(MARION_TEST_SCENE_DIR) / "marion-cell-render.so")
                           ->createRenderer(firstResources, data);
    const auto second =
        load(std::filesystem::path(MARION_TEST_PLUGIN_DIR) / "marion-cell-render-variant.so")
            ->createRenderer(secondResources, data);
    const Image dark = render(*first);
    const Image light = render(*second);
    // The corner is background in both: dark in the first build, light in the second.
    const auto corner = [](const Image& image) {
        const std::uint8_t* p = image.bytes().data();
        return int(p[0]) + int(p[1]) + int(p[2]);
    };
    EXPECT_LT(corner(dark), 150);
    EXPECT_GT(corner(light), 550);
    // And the first still renders as before once the second has run.
    EXPECT_EQ(test::differingPixels(dark, render(*first)), 0u);
}

} // namespace
} // namespace marion
