// Golden images of the cell scene: each surface style alone, and the
// composite of every layer kind, without and with the screen-space effects.
#include "GlTest.h"
#include "GoldenImage.h"
#include "SyntheticCell.h"

#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scenes/CellScene.h>

#include <gtest/gtest.h>

namespace marion {
namespace {

class CellGoldenGLTest : public test::GLTest {
protected:
    ResourceManager resources{projectShaders()};
    CellScene scene{resources, test::makeTestCell()};

    Image render(const ParameterSet& parameters) {
        const Extent size{256, 192};
        return readColour(
            scene.render({size, scene.framingCamera(40.0f, 256.0f / 192.0f)}, parameters));
    }
    ParameterSet only(const std::string& layer) {
        ParameterSet p = scene.defaults();
        for (const CellLayer& l : scene.cell().layers) {
            p.set(l.name + ".visible", l.name == layer);
        }
        return p;
    }
};

TEST_F(CellGoldenGLTest, MembraneFresnelAndContours) {
    EXPECT_TRUE(test::matchesGolden(render(only("membrane")).view(), "cell-membrane"));
}

TEST_F(CellGoldenGLTest, NucleusToneAndContours) {
    EXPECT_TRUE(test::matchesGolden(render(only("nucleus")).view(), "cell-nucleus"));
}

TEST_F(CellGoldenGLTest, CompositeOfEveryLayerKind) {
    ParameterSet p = scene.defaults();
    p.set("dna.visible", true);
    p.set("nucleus.opacity", 0.4);
    EXPECT_TRUE(test::matchesGolden(render(p).view(), "cell-composite"));
}

TEST_F(CellGoldenGLTest, CompositeWithOcclusionFogAndDepthOfField) {
    ParameterSet p = scene.defaults();
    p.set("dna.visible", true);
    p.set("nucleus.opacity", 0.4);
    p.set("effects.ambient_occlusion", 0.6);
    p.set("effects.fog", 0.3);
    p.set("effects.depth_of_field", 0.5);
    EXPECT_TRUE(test::matchesGolden(render(p).view(), "cell-composite-effects"));
}

} // namespace
} // namespace marion
