// Properties of the cell scene that cannot hold by accident.
#include "GlTest.h"
#include "PixelCompare.h"
#include "SyntheticCell.h"

#include <marion/core/Error.h>
#include <marion/data/Mesh.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/LayerPasses.h>
#include <marion/scenes/CellScene.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

namespace marion {
namespace {

using test::ball;

CellLayer surface(const std::string& name, std::shared_ptr<const Mesh> mesh) {
    CellLayer layer;
    layer.name = name;
    layer.kind = LayerKind::Surface;
    layer.mesh = std::move(mesh);
    layer.key = name + "-v1";
    return layer;
}

// A membrane ball (radius 5) holding a nucleus ball (radius 2) off-centre.
std::shared_ptr<const CellData> cell() {
    auto data = std::make_shared<CellData>();
    data->name = "test";
    data->layers.push_back(surface("membrane", ball(glm::vec3(0.0f), 5.0f)));
    data->layers.push_back(surface("nucleus", ball({1.0f, 0.0f, 0.5f}, 2.0f)));
    return data;
}

class CellSceneGLTest : public test::GLTest {
protected:
    ResourceManager resources{projectShaders()};

    Image render(CellScene& scene, const ParameterSet& parameters, Extent size = {96, 64},
                 FrameReport* report = nullptr, std::optional<Camera> camera = std::nullopt) {
        const Camera c =
            camera.value_or(scene.framingCamera(40.0f, float(size.width) / float(size.height)));
        return readColour(scene.render({size, c}, parameters, report));
    }
};

TEST_F(CellSceneGLTest, TheSameRequestTwiceGivesIdenticalPixels) {
    CellScene scene(resources, cell());
    const ParameterSet parameters = scene.defaults();
    const Image a = render(scene, parameters);
    const Image b = render(scene, parameters);
    EXPECT_EQ(test::differingPixels(a, b), 0u);
}

TEST_F(CellSceneGLTest, HidingALayerChangesExactlyItsPixels) {
    CellScene scene(resources, cell());
    ParameterSet all = scene.defaults();
    ParameterSet noNucleus = scene.defaults();
    noNucleus.set("nucleus.visible", false);
    ParameterSet onlyNucleus = scene.defaults();
    onlyNucleus.set("membrane.visible", false);
    const Image a = render(scene, all);
    const Image b = render(scene, noNucleus);
    const Image nucleus = render(scene, onlyNucleus);
    const Image background = [&] {
        ParameterSet none = scene.defaults();
        none.set("membrane.visible", false);
        none.set("nucleus.visible", false);
        return render(scene, none);
    }();
    const test::PixelChanges changes = test::changesByCoverage(a, b, nucleus, background);
    EXPECT_FALSE(changes.firstOutsideX.has_value())
        << "pixel " << changes.firstOutsideX.value_or(-1) << ","
        << changes.firstOutsideY.value_or(-1) << " changed outside the nucleus";
    const std::size_t changed = changes.inside;
    EXPECT_GT(changed, 50u) << "hiding the nucleus changed its pixels";
}

TEST_F(CellSceneGLTest, MembraneOpacityZeroEqualsMembraneHidden) {
    CellScene scene(resources, cell());
    ParameterSet transparent = scene.defaults();
    transparent.set("membrane.opacity", 0.0);
    ParameterSet hidden = scene.defaults();
    hidden.set("membrane.visible", false);
    FrameReport report;
    EXPECT_EQ(
        test::differingPixels(render(scene, transparent, {96, 64}, &report), render(scene, hidden)),
        0u);
    for (const auto& pass : report.passes) {
        EXPECT_NE(pass.layer, "membrane") << "opacity 0 runs no pass of the layer";
    }
}

TEST_F(CellSceneGLTest, ANearObjectOccludesAFarOneWhateverTheLayerOrder) {
    for (const bool nearFirst : {true, false}) {
        auto data = std::make_shared<CellData>();
        CellLayer nearBall = surface("near", ball({0.0f, 0.0f, 4.0f}, 1.0f));
        CellLayer farBall = surface("far", ball({0.0f, 0.0f, -4.0f}, 3.0f));
        data->layers = nearFirst ? std::vector<CellLayer>{nearBall, farBall}
                                 : std::vector<CellLayer>{farBall, nearBall};
        CellScene scene(resources, data);
        ParameterSet parameters = scene.defaults();
        for (const char* n : {"near", "far"}) {
            parameters.set(std::string(n) + ".opacity", 1.0);
            parameters.set(std::string(n) + ".fresnel", 0.0);
            parameters.set(std::string(n) + ".contour_width", 0.0);
        }
        parameters.set("near.colour", glm::vec3(1.0f, 0.0f, 0.0f));
        parameters.set("far.colour", glm::vec3(0.0f, 0.0f, 1.0f));
        Camera camera;
        camera.eye = {0.0f, 0.0f, 20.0f};
        camera.target = glm::vec3(0.0f);
        camera.up = {0.0f, 1.0f, 0.0f};
        const Image image = render(scene, parameters, {64, 64}, nullptr, camera);
        const std::uint8_t* centre = image.view().pixel(32, 32);
        EXPECT_GT(centre[0], 100) << "near (red) in front, near first: " << nearFirst;
        EXPECT_LT(centre[2], 40) << "far (blue) hidden, near first: " << nearFirst;
        const std::uint8_t* side =
            image.view().pixel(32, 24); // 8 px up: past the near ball, on the far
        EXPECT_GT(side[2], 60) << "the far ball shows where the near one does not cover it";
    }
}

TEST_F(CellSceneGLTest, OnlyTheNucleusVisibleRunsOnlyItsPasses) {
    CellScene scene(resources, cell());
    ParameterSet parameters = scene.defaults();
    parameters.set("membrane.visible", false);
    FrameReport report;
    (void)render(scene, parameters, {64, 48}, &report);
    std::vector<std::string> names;
    for (const auto& pass : report.passes) {
        names.push_back(pass.name);
        EXPECT_TRUE(pass.effect.empty()) << pass.name;
        EXPECT_TRUE(pass.layer.empty() || pass.layer == "nucleus") << pass.name;
    }
    EXPECT_EQ(names, (std::vector<std::string>{"nucleus.surface", "nucleus.contour", "composite",
                                               "present"}));
    EXPECT_NE(report.toJson().find("\"layer\": null"), std::string::npos);
}

TEST_F(CellSceneGLTest, AllLayersHiddenGivesTheBackgroundOnly) {
    CellScene scene(resources, cell());
    ParameterSet parameters = scene.defaults();
    parameters.set("membrane.visible", false);
    parameters.set("nucleus.visible", false);
    parameters.set("effects.background", glm::vec3(0.2f, 0.4f, 0.6f));
    const Image image = render(scene, parameters);
    for (int y = 0; y < image.height(); ++y) {
        for (int x = 0; x < image.width(); ++x) {
            const std::uint8_t* p = image.view().pixel(x, y);
            ASSERT_NEAR(p[0], 51, 1);
            ASSERT_NEAR(p[1], 102, 1);
            ASSERT_NEAR(p[2], 153, 1);
        }
    }
}

TEST_F(CellSceneGLTest, CameraInsideTheCellRendersFinitely) {
    CellScene scene(resources, cell());
    Camera inside;
    inside.eye = {-2.0f, 0.0f, 0.0f};
    inside.target = {1.0f, 0.0f, 0.5f};
    inside.up = {0.0f, 0.0f, 1.0f};
    const Image image = render(scene, scene.defaults(), {64, 64}, nullptr, inside);
    const std::uint8_t* centre = image.view().pixel(32, 32);
    EXPECT_GT(centre[2], 80) << "the nucleus ahead is seen from inside the membrane";
}

// The linear depth of attachment 1 of a frame rendered with depth, as a
// vector with row 0 at the bottom.
std::vector<float> depthOf(const RenderTarget& target) {
    const Extent size = target.size();
    std::vector<float> depth(static_cast<std::size_t>(size.width) *
                             static_cast<std::size_t>(size.height));
    glGetTextureImage(target.colour(1).id(), 0, GL_RED, GL_FLOAT,
                      static_cast<GLsizei>(depth.size() * sizeof(float)), depth.data());
    return depth;
}

TEST_F(CellSceneGLTest, ADepthRequestAddsTheCompositeDepthAndChangesNoPixel) {
    CellScene scene(resources, cell());
    const Extent size{96, 64};
    const Camera camera = scene.framingCamera(40.0f, 1.5f);
    FrameReport plain;
    const Image without = readColour(scene.render({size, camera}, scene.defaults(), &plain));
    FrameReport deep;
    const RenderTarget& target =
        scene.render({size, camera, std::nullopt, true}, scene.defaults(), &deep);
    EXPECT_EQ(test::differingPixels(without, readColour(target)), 0u);
    // Only the frame that asks for it copies its depth out.
    const auto has = [](const FrameReport& report) {
        return std::any_of(report.passes.begin(), report.passes.end(),
                           [](const FrameReport::Pass& p) { return p.name == "depth-out"; });
    };
    EXPECT_FALSE(has(plain));
    EXPECT_TRUE(has(deep));
    // The membrane ball (radius 5 about the origin) in the middle; nothing
    // in the corner, also outside the frame's render area.
    const std::vector<float> depth = depthOf(target);
    const float distance = glm::length(camera.eye - camera.target);
    const float middle = depth[static_cast<std::size_t>(32 * 96 + 48)];
    EXPECT_GT(middle, distance - 5.1f);
    EXPECT_LT(middle, distance + 5.1f);
    EXPECT_EQ(depth[0], EMPTY_DEPTH);
    EXPECT_EQ(depth.back(), EMPTY_DEPTH);
}

TEST_F(CellSceneGLTest, ExtremeAspectRatiosRender) {
    CellScene scene(resources, cell());
    for (const Extent size : {Extent{1, 4096}, Extent{4096, 1}}) {
        const Image image = render(scene, scene.defaults(), size);
        EXPECT_EQ(image.width(), size.width);
        EXPECT_EQ(image.height(), size.height);
    }
}

TEST_F(CellSceneGLTest, ReversedZResolvesDepthsFromNearTenThousandthToFarMillion) {
    // Two balls 0.5 µm apart seen from 1000 µm with near 1e-4 and far 1e6: a
    // 24-bit standard depth buffer cannot tell them apart at this ratio.
    auto data = std::make_shared<CellData>();
    data->layers.push_back(surface("back", ball({0.0f, 0.0f, -0.5f}, 10.0f)));
    data->layers.push_back(surface("front", ball({0.0f, 0.0f, 0.0f}, 10.0f)));
    CellScene scene(resources, data);
    Camera camera;
    camera.eye = {0.0f, 0.0f, 1000.0f};
    camera.target = glm::vec3(0.0f);
    camera.up = {0.0f, 1.0f, 0.0f};
    camera.fovDeg = 2.0f;
    ParameterSet parameters = scene.defaults();
    for (const char* n : {"back", "front"}) {
        parameters.set(std::string(n) + ".opacity", 1.0);
        parameters.set(std::string(n) + ".contour_width", 0.0);
    }
    parameters.set("front.colour", glm::vec3(1.0f, 0.0f, 0.0f));
    parameters.set("back.colour", glm::vec3(0.0f, 0.0f, 1.0f));
    const FrameView view = makeReversedZFrameView(camera, 1.0f, DepthRange{1e-4f, 1e6f});
    EXPECT_TRUE(view.reversedZ);
    const glm::vec4 a = view.projection * view.view * glm::vec4(0.0f, 0.0f, 10.0f, 1.0f);
    const glm::vec4 b = view.projection * view.view * glm::vec4(0.0f, 0.0f, 9.5f, 1.0f);
    EXPECT_GT(a.z / a.w, b.z / b.w) << "nearer is larger in reversed Z";
    EXPECT_GT(a.z / a.w - b.z / b.w, 4.0f * std::numeric_limits<float>::epsilon() * (a.z / a.w));
    const Image image =
        readColour(scene.render({{32, 32}, camera, DepthRange{1e-4f, 1e6f}}, parameters));
    EXPECT_GT(image.view().pixel(16, 16)[0], 100) << "the front ball wins";
    EXPECT_LT(image.view().pixel(16, 16)[2], 60);
}

TEST_F(CellSceneGLTest, BadRequestsAreRefusedBeforeAnyGlWork) {
    CellScene scene(resources, cell());
    const auto countsBefore = resources.counts();
    Camera same;
    same.eye = same.target = glm::vec3(1.0f);
    EXPECT_THROW((void)scene.render({{64, 64}, same}, scene.defaults()), ConfigError);
    Camera parallel;
    parallel.up = parallel.target - parallel.eye;
    EXPECT_THROW((void)scene.render({{64, 64}, parallel}, scene.defaults()), ConfigError);
    EXPECT_THROW((void)scene.render({{0, 64}, scene.framingCamera()}, scene.defaults()),
                 ConfigError);
    CellScene other(resources, cell());
    EXPECT_THROW((void)scene.render({{64, 64}, scene.framingCamera()}, other.defaults()),
                 ConfigError);
    const auto countsAfter = resources.counts();
    EXPECT_EQ(countsAfter.renderTargets, countsBefore.renderTargets);
    EXPECT_EQ(countsAfter.programs, countsBefore.programs);
    EXPECT_EQ(countsAfter.datasets, countsBefore.datasets) << "nothing was uploaded";
}

TEST_F(CellSceneGLTest, TheSchemaIsDerivedFromTheLayers) {
    CellScene scene(resources, cell());
    const ParameterSchema& schema = *scene.schema();
    ASSERT_NE(schema.find("membrane.fresnel"), nullptr);
    ASSERT_NE(schema.find("nucleus.tone"), nullptr);
    ASSERT_NE(schema.find("effects.fog"), nullptr);
    EXPECT_EQ(schema.find("mitochondria.visible"), nullptr) << "no such layer in this cell";
    EXPECT_EQ(schema.find("membrane.opacity")->group, "membrane");
    const std::string json = schema.toJson();
    EXPECT_NE(json.find("\"name\":\"nucleus.contour_width\""), std::string::npos)
        << json.substr(0, 300);
}

} // namespace
} // namespace marion

namespace marion {
namespace {

CellLayer fibreLayer(const std::string& name, std::shared_ptr<const FibreSet> fibres) {
    CellLayer layer;
    layer.name = name;
    layer.kind = LayerKind::Fibres;
    layer.fibres = std::move(fibres);
    layer.key = name + "-v1";
    return layer;
}

// Where `p` lands in the frame of `camera`, as a fraction of the half
// width and height from the centre (0: the centre, 1: the edge).
glm::vec2 frameOffset(const Camera& camera, float aspect, glm::vec3 p) {
    const glm::vec4 clip =
        camera.projection(aspect, 0.1f, 1000.0f) * camera.view() * glm::vec4(p, 1.0f);
    return glm::vec2(clip) / clip.w;
}

TEST_F(CellSceneGLTest, TheDefaultViewFramesTheCellNotAStrayFibre) {
    // A membrane ball at the origin and a fibre 200 µm away: a stray line
    // such as a bright slice thins into.
    auto data = std::make_shared<CellData>();
    data->name = "stray";
    data->layers.push_back(surface("membrane", ball(glm::vec3(0.0f), 5.0f)));
    auto stray = std::make_shared<FibreSet>();
    // Many points, so that the stray line is no statistical outlier of a few.
    std::vector<glm::vec3> line;
    for (int i = 0; i < 4000; ++i) {
        line.emplace_back(200.0f + 0.01f * float(i), 0.0f, 0.0f);
    }
    stray->addFibre(0, line);
    data->layers.push_back(fibreLayer("mitochondria", stray));

    const float aspect = 16.0f / 9.0f;
    const auto offsetOfTheCell = [&](std::shared_ptr<CellData> cell) {
        CellScene scene(resources, cell);
        const Camera camera = scene.framingCamera(40.0f, aspect);
        // The membrane's extent in the frame: how much of it the cell fills.
        const glm::vec2 centre = frameOffset(camera, aspect, glm::vec3(0.0f));
        const glm::vec2 side = frameOffset(camera, aspect, glm::vec3(0.0f, 0.0f, 5.0f));
        return std::pair{glm::length(centre), glm::length(side - centre)};
    };
    // Without a "cell" the stray line holds 4000 of the points, more than
    // an outlier box leaves out: the plain bounds frame both.
    const auto [plainOffset, plainSize] = offsetOfTheCell(data);
    EXPECT_GT(plainOffset, 0.3f) << "the premise: the stray line pulls the view off the cell";
    // With the cell named, the view frames it alone, centred and large.
    auto named = std::make_shared<CellData>(*data);
    named->cell = "membrane";
    const auto [offset, size] = offsetOfTheCell(named);
    EXPECT_LT(offset, 0.05f);
    EXPECT_GT(size, 0.5f);
    EXPECT_GT(size, 5.0f * plainSize);
}

TEST_F(CellSceneGLTest, WithoutACellIsolatedOutliersAreLeftOutOfTheView) {
    // The membrane's 2562 vertices and 12 stray points far away: fewer
    // than the 1 % the robust box leaves out.
    auto data = std::make_shared<CellData>();
    data->name = "outliers";
    data->layers.push_back(surface("membrane", ball(glm::vec3(0.0f), 5.0f)));
    auto stray = std::make_shared<FibreSet>();
    for (int i = 0; i < 6; ++i) {
        const std::vector<glm::vec3> pair = {{300.0f, float(i), 0.0f}, {301.0f, float(i), 0.0f}};
        stray->addFibre(std::uint32_t(i), pair);
    }
    data->layers.push_back(fibreLayer("mitochondria", stray));
    CellScene scene(resources, data);
    const float aspect = 16.0f / 9.0f;
    const Camera camera = scene.framingCamera(40.0f, aspect);
    EXPECT_LT(glm::length(frameOffset(camera, aspect, glm::vec3(0.0f))), 0.05f);
    EXPECT_GT(glm::length(frameOffset(camera, aspect, glm::vec3(0.0f, 0.0f, 5.0f)) -
                          frameOffset(camera, aspect, glm::vec3(0.0f))),
              0.5f);
}

} // namespace
} // namespace marion
