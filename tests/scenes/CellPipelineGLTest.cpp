// The whole pipeline of a cell frame (surfaces, metaball fibres, a ray-cast
// volume, compositing and the screen-space effects): which passes a frame
// runs, and properties of its pixels that cannot hold by accident.
#include "GlTest.h"
#include "PixelCompare.h"
#include "SyntheticCell.h"

#include <marion/data/Mesh.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scenes/CellScene.h>

#include <glm/trigonometric.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace marion {
namespace {

class CellPipelineGLTest : public test::GLTest {
protected:
    ResourceManager resources{projectShaders()};

    Image render(CellScene& scene, const ParameterSet& parameters, Extent size = {128, 96},
                 FrameReport* report = nullptr) {
        const Camera c = scene.framingCamera(40.0f, float(size.width) / float(size.height));
        return readColour(scene.render({size, c}, parameters, report));
    }
    static std::set<std::string> passNames(const FrameReport& report) {
        std::set<std::string> names;
        for (const FrameReport::Pass& pass : report.passes) {
            names.insert(pass.name);
        }
        return names;
    }
    // Passes, counting each step fused into another ("a+b") as one more.
    static std::size_t steps(const FrameReport& report) {
        std::size_t count = 0;
        for (const FrameReport::Pass& pass : report.passes) {
            count +=
                1 + static_cast<std::size_t>(std::count(pass.name.begin(), pass.name.end(), '+'));
        }
        return count;
    }
    static ParameterSet everything(const CellScene& scene) {
        ParameterSet p = scene.defaults();
        p.set("dna.visible", true);
        p.set("effects.ambient_occlusion", 0.6);
        p.set("effects.fog", 0.3);
        p.set("effects.depth_of_field", 0.5);
        return p;
    }
};

TEST_F(CellPipelineGLTest, OnlyTheNucleusWithEffectsOffRunsNoFibreVolumeOrEffectPass) {
    CellScene scene(resources, test::makeTestCell());
    ParameterSet parameters = everything(scene);
    for (const char* layer : {"membrane", "mitochondria", "dna"}) {
        parameters.set(std::string(layer) + ".visible", false);
    }
    for (const char* effect : {"ambient_occlusion", "fog", "depth_of_field"}) {
        parameters.set(std::string("effects.") + effect, 0.0);
    }
    FrameReport report;
    (void)render(scene, parameters, {128, 96}, &report);
    ASSERT_FALSE(report.passes.empty());
    bool nucleus = false;
    for (const FrameReport::Pass& pass : report.passes) {
        EXPECT_TRUE(pass.layer.empty() || pass.layer == "nucleus") << pass.name;
        EXPECT_TRUE(pass.effect.empty()) << pass.name;
        EXPECT_EQ(pass.name.find("effects."), std::string::npos) << pass.name;
        nucleus = nucleus || pass.layer == "nucleus";
    }
    EXPECT_TRUE(nucleus);
}

TEST_F(CellPipelineGLTest, EveryVisibleKindAndEffectRunsItsPasses) {
    CellScene scene(resources, test::makeTestCell());
    FrameReport report;
    (void)render(scene, everything(scene), {128, 96}, &report);
    const std::set<std::string> names = passNames(report);
    for (const char* expected :
         {"membrane.surface", "nucleus.surface", "mitochondria.impostors",
          "mitochondria.blur.horizontal", "mitochondria.blur.vertical+shading", "dna.raycast",
          "composite", "effects.ambient_occlusion", "effects.ambient_occlusion.blur+fog",
          "effects.depth_of_field+present"}) {
        EXPECT_TRUE(names.count(expected) == 1) << expected << " did not run";
    }
    std::set<std::string> effects;
    for (const FrameReport::Pass& pass : report.passes) {
        if (!pass.effect.empty()) {
            effects.insert(pass.effect);
            EXPECT_TRUE(pass.layer.empty()) << pass.name;
        }
    }
    // Fog works pixel by pixel, so it runs in the occlusion's blur pass.
    EXPECT_EQ(effects, (std::set<std::string>{"ambient_occlusion", "ambient_occlusion+fog",
                                              "depth_of_field"}));
}

// Which pass presents and which steps join it follows from the effects that
// are on: presenting joins the last effect, fog the occlusion's blur.
TEST_F(CellPipelineGLTest, PointwiseStepsJoinThePassBeforeThem) {
    CellScene scene(resources, test::makeTestCell());
    struct Case {
        double ao, fog, dof;
        std::vector<std::string> tail; // the effect and present passes, in order
    };
    const std::vector<Case> cases{
        {0, 0, 0, {"present"}},
        {0.5, 0, 0, {"effects.ambient_occlusion", "effects.ambient_occlusion.blur+present"}},
        {0, 0.5, 0, {"effects.fog+present"}},
        {0, 0, 0.5, {"effects.depth_of_field+present"}},
        {0.5, 0.5, 0, {"effects.ambient_occlusion", "effects.ambient_occlusion.blur+fog+present"}},
        {0, 0.5, 0.5, {"effects.fog", "effects.depth_of_field+present"}},
        {0.5,
         0.5,
         0.5,
         {"effects.ambient_occlusion", "effects.ambient_occlusion.blur+fog",
          "effects.depth_of_field+present"}},
    };
    for (const Case& c : cases) {
        ParameterSet parameters = scene.defaults();
        parameters.set("effects.ambient_occlusion", c.ao);
        parameters.set("effects.fog", c.fog);
        parameters.set("effects.depth_of_field", c.dof);
        FrameReport report;
        (void)render(scene, parameters, {64, 48}, &report);
        std::vector<std::string> tail;
        bool afterComposite = false;
        for (const FrameReport::Pass& pass : report.passes) {
            if (afterComposite) {
                tail.push_back(pass.name);
            }
            afterComposite = afterComposite || pass.name == "composite";
        }
        EXPECT_EQ(tail, c.tail) << "ao " << c.ao << ", fog " << c.fog << ", dof " << c.dof;
    }
}

// The schema's frame-cost hints tell the balancer that a parameter's `off`
// value skips work; the pass graph must agree, or the balancer would time a
// saving that never happens.
TEST_F(CellPipelineGLTest, EveryFrameCostHintsOffValueRunsFewerPasses) {
    CellScene scene(resources, test::makeTestCell());
    int checked = 0;
    for (const ParameterSpec& spec : scene.defaults().schema().specs()) {
        if (!spec.cost.off) {
            continue;
        }
        const auto on = std::find_if(spec.cost.samples.begin(), spec.cost.samples.end(),
                                     [&](double v) { return v != *spec.cost.off; });
        ASSERT_NE(on, spec.cost.samples.end()) << spec.name << ": no value but off is timed";
        ParameterSet parameters = everything(scene);
        FrameReport offReport;
        FrameReport onReport;
        parameters.set(spec.name, *spec.cost.off);
        (void)render(scene, parameters, {64, 48}, &offReport);
        parameters.set(spec.name, *on);
        (void)render(scene, parameters, {64, 48}, &onReport);
        EXPECT_LT(steps(offReport), steps(onReport))
            << spec.name << " = " << *spec.cost.off << " should skip a pass or a fused step";
        ++checked;
    }
    EXPECT_GE(checked, 5); // effects, contours, blurs
}

// A gated setting (a sample count) matters only while its gate (the effect)
// is on: with the effect off, no value of it runs a pass.
TEST_F(CellPipelineGLTest, AGatedFrameCostSettingRunsNothingWhileItsEffectIsOff) {
    CellScene scene(resources, test::makeTestCell());
    int checked = 0;
    for (const ParameterSpec& spec : scene.defaults().schema().specs()) {
        if (spec.cost.gate.empty()) {
            continue;
        }
        ParameterSet parameters = scene.defaults();
        parameters.set(spec.cost.gate, 0.0);
        FrameReport base;
        (void)render(scene, parameters, {64, 48}, &base);
        for (const double value : spec.cost.samples) {
            parameters.set(spec.name, value);
            FrameReport report;
            (void)render(scene, parameters, {64, 48}, &report);
            EXPECT_EQ(passNames(report), passNames(base)) << spec.name << " = " << value;
        }
        ++checked;
    }
    EXPECT_GE(checked, 2); // the sample counts of occlusion and depth of field
}

TEST_F(CellPipelineGLTest, BlurRadiusZeroSkipsTheBlurPasses) {
    CellScene scene(resources, test::makeTestCell());
    ParameterSet parameters = scene.defaults();
    parameters.set("mitochondria.blur_radius", 0.0);
    FrameReport report;
    (void)render(scene, parameters, {128, 96}, &report);
    const std::set<std::string> names = passNames(report);
    EXPECT_EQ(names.count("mitochondria.impostors"), 1u);
    EXPECT_EQ(names.count("mitochondria.blur.horizontal"), 0u);
    EXPECT_EQ(names.count("mitochondria.blur.vertical+shading"), 0u);
    EXPECT_EQ(names.count("mitochondria.shading"), 1u) << "shaded without the blur";
}

TEST_F(CellPipelineGLTest, ZeroRadiusSpheresEqualHiddenFibres) {
    CellScene scene(resources, test::makeTestCell());
    ParameterSet zero = scene.defaults();
    zero.set("mitochondria.sphere_radius_um", 0.0);
    ParameterSet hidden = scene.defaults();
    hidden.set("mitochondria.visible", false);
    FrameReport report;
    const Image a = render(scene, zero, {128, 96}, &report);
    EXPECT_EQ(test::differingPixels(a, render(scene, hidden)), 0u);
    for (const FrameReport::Pass& pass : report.passes) {
        EXPECT_NE(pass.layer, "mitochondria") << pass.name;
    }
}

TEST_F(CellPipelineGLTest, HidingTheFibresChangesOnlyPixelsTheyCover) {
    CellScene scene(resources, test::makeTestCell());
    ParameterSet all = scene.defaults();
    ParameterSet noFibres = scene.defaults();
    noFibres.set("mitochondria.visible", false);
    ParameterSet onlyFibres = scene.defaults();
    onlyFibres.set("membrane.visible", false);
    onlyFibres.set("nucleus.visible", false);
    ParameterSet none = onlyFibres;
    none.set("mitochondria.visible", false);
    const Image a = render(scene, all);
    const Image b = render(scene, noFibres);
    const Image fibresAlone = render(scene, onlyFibres);
    const Image background = render(scene, none);
    const test::PixelChanges changes = test::changesByCoverage(a, b, fibresAlone, background);
    EXPECT_FALSE(changes.firstOutsideX.has_value())
        << "pixel " << changes.firstOutsideX.value_or(-1) << ","
        << changes.firstOutsideY.value_or(-1) << " changed outside the fibres";
    const std::size_t changed = changes.inside;
    EXPECT_GT(changed, 100u);
}

TEST_F(CellPipelineGLTest, VolumeOpacityZeroEqualsHiddenAndShowingItChangesPixels) {
    CellScene scene(resources, test::makeTestCell());
    ParameterSet hidden = scene.defaults();
    hidden.set("nucleus.visible", false);
    ParameterSet transparent = hidden;
    transparent.set("dna.visible", true);
    transparent.set("dna.opacity", 0.0);
    ParameterSet shown = hidden;
    shown.set("dna.visible", true);
    const Image h = render(scene, hidden);
    EXPECT_EQ(test::differingPixels(h, render(scene, transparent)), 0u);
    EXPECT_GT(test::differingPixels(h, render(scene, shown)), 100u);
}

TEST_F(CellPipelineGLTest, FibresOfOneVertexRender) {
    const auto onlyFibres = [](const CellScene& s) {
        ParameterSet p = s.defaults();
        p.set("membrane.visible", false);
        p.set("nucleus.visible", false);
        return p;
    };
    CellScene scene(resources, test::makeTestCell(3));
    CellScene rings(resources, test::makeTestCell(0));
    // The three single-vertex fibres add pixels to the rings' picture.
    const Image withSingles = render(scene, onlyFibres(scene), {256, 192});
    const Image ringsOnly = render(rings, onlyFibres(rings), {256, 192});
    EXPECT_GT(test::differingPixels(withSingles, ringsOnly), 10u);
}

// Frame textures are pooled from frame to frame, so a pass that leaves any
// pixel unwritten (a skipped clear, a draw limited to some pixels) would show
// the frame before through it: each layer alone (whose targets then come
// back to it) and everything on, after a frame from another side.
TEST_F(CellPipelineGLTest, AFrameKeepsNothingOfTheFrameBefore) {
    const Extent size{128, 96};
    const auto cases = [](const CellScene& scene) {
        std::vector<std::pair<std::string, ParameterSet>> made{{"everything", everything(scene)}};
        for (const std::string layer : {"membrane", "nucleus", "mitochondria", "dna"}) {
            ParameterSet alone = scene.defaults();
            for (const std::string other : {"membrane", "nucleus", "mitochondria", "dna"}) {
                alone.set(other + ".visible", other == layer);
            }
            made.emplace_back(layer + " alone", alone);
        }
        return made;
    };
    CellScene used(resources, test::makeTestCell());
    const Camera framing = used.framingCamera(40.0f, float(size.width) / float(size.height));
    Camera turned = framing;
    const glm::vec3 offset = framing.eye - framing.target;
    turned.eye = framing.target + glm::vec3(-offset.y, offset.x, offset.z);
    const auto usedCases = cases(used);
    for (std::size_t i = 0; i < usedCases.size(); ++i) {
        const auto& [name, parameters] = usedCases[i];
        CellScene fresh(resources, test::makeTestCell());
        const ParameterSet freshParameters = cases(fresh)[i].second;
        // Both scenes render the same frames but the first.
        (void)readColour(used.render({size, framing}, parameters));
        (void)readColour(fresh.render({size, turned}, freshParameters));
        const Image afterAnother = readColour(used.render({size, turned}, parameters));
        const Image afterItself = readColour(fresh.render({size, turned}, freshParameters));
        EXPECT_EQ(test::differingPixels(afterAnother, afterItself), 0u) << name;
    }
}

TEST_F(CellPipelineGLTest, EverythingOnIsDeterministicAtExtremeAspectsAndInside) {
    CellScene scene(resources, test::makeTestCell());
    const ParameterSet parameters = everything(scene);
    const Image a = render(scene, parameters);
    EXPECT_EQ(test::differingPixels(a, render(scene, parameters)), 0u);
    for (const Extent size : {Extent{1, 4096}, Extent{4096, 1}}) {
        const Image tall = render(scene, parameters, size);
        EXPECT_EQ(test::differingPixels(tall, render(scene, parameters, size)), 0u)
            << size.width << "x" << size.height;
    }
    // From inside the nucleus, everything on: renders, and the same twice.
    Camera inside;
    inside.eye = {1.0f, 0.0f, 0.5f};
    inside.target = {4.0f, 0.0f, 0.5f};
    const Image in1 = readColour(scene.render({{96, 64}, inside}, parameters));
    const Image in2 = readColour(scene.render({{96, 64}, inside}, parameters));
    EXPECT_EQ(test::differingPixels(in1, in2), 0u);
}

} // namespace
} // namespace marion
