// Screen-space effects on synthetic composites (paper §3.4): ambient
// occlusion darkens creases and nothing flat, depth of field blurs by depth
// without halos, fog grows with depth; each adds exactly its passes and
// stays finite on degenerate frames.
#include "GlTest.h"
#include "LayerTestHarness.h"

#include <marion/composite/Present.h>
#include <marion/composite/ScreenSpaceEffects.h>
#include <marion/gl/GlFrameGraphBackend.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/ResourceManager.h>
#include <marion/gl/ReversedZ.h>
#include <marion/render/LayerPasses.h>

#include <glm/trigonometric.hpp>
#include <glm/vec4.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace marion {
namespace {

using ScreenSpaceEffectsGLTest = test::GLTest;

// Where a test's background pixels come from: not black, so a copy is told
// apart from a pass that writes zero.
const glm::vec4 BACKGROUND{0.25f, 0.5f, 0.125f, 0.0f};
constexpr float EYE_DISTANCE = 100.0f; // µm from the eye to the camera target
constexpr float FOV_DEG = 40.0f;

// A composite as the compositor hands it over: premultiplied RGBA and linear
// depth, row 0 at the top.
struct Composite {
    Extent size;
    std::vector<float> colour;
    std::vector<float> depth;

    explicit Composite(Extent extent)
        : size(extent)
        , colour(pixels() * 4)
        , depth(pixels(), EMPTY_DEPTH) {
        for (std::size_t i = 0; i < pixels(); ++i) {
            std::copy_n(&BACKGROUND[0], 4, colour.data() + i * 4);
        }
    }
    [[nodiscard]] std::size_t pixels() const {
        return static_cast<std::size_t>(size.width) * static_cast<std::size_t>(size.height);
    }
    [[nodiscard]] std::size_t index(int x, int y) const {
        return static_cast<std::size_t>(y) * static_cast<std::size_t>(size.width) +
               static_cast<std::size_t>(x);
    }
    void set(int x, int y, glm::vec4 c, float d) {
        std::copy_n(&c[0], 4, colour.data() + index(x, y) * 4);
        depth[index(x, y)] = d;
    }
    [[nodiscard]] glm::vec4 at(int x, int y) const {
        const float* c = colour.data() + index(x, y) * 4;
        return {c[0], c[1], c[2], c[3]};
    }
};

struct EffectRun {
    Extent size;
    std::vector<float> rgba; // row 0 at the top
    std::vector<FrameGraph::ExecutedPass> passes;
    [[nodiscard]] glm::vec4 at(int x, int y) const {
        const float* c =
            rgba.data() + (static_cast<std::size_t>(y) * static_cast<std::size_t>(size.width) +
                           static_cast<std::size_t>(x)) *
                              4;
        return {c[0], c[1], c[2], c[3]};
    }
};

using AddEffect =
    std::function<FrameResource(FrameGraph&, const EffectFrame&, FrameResource, FrameResource)>;

// The camera looks down -z at the origin from EYE_DISTANCE.
FrameView cameraView(Extent size, DepthRange range = {10.0f, 300.0f}) {
    Camera camera;
    camera.eye = {0.0f, 0.0f, EYE_DISTANCE};
    camera.target = {0.0f, 0.0f, 0.0f};
    camera.fovDeg = FOV_DEG;
    return makeReversedZFrameView(
        camera, static_cast<float>(size.width) / static_cast<float>(size.height), range);
}

struct Uploaded {
    FrameResource colour;
    FrameResource depth;
};

// Passes "colour" and "depth" that upload `input` as the compositor's output.
Uploaded uploadComposite(FrameGraph& graph, const Composite& input) {
    return {
        test::addUploadPass(graph, "colour", {input.size, TextureFormat::RGBA16F}, input.colour),
        test::addUploadPass(graph, "depth", {input.size, TextureFormat::R32F}, input.depth)};
}

// Uploads `input`, adds the effect(s) and reads the resulting colour back.
EffectRun runEffect(ResourceManager& resources, const Composite& input, const FrameView& view,
                    const AddEffect& add) {
    const Extent size = input.size;
    FrameGraph graph;
    const EffectFrame frame{view, size, resources, glm::vec3(0.0f)};
    const auto [colour, depth] = uploadComposite(graph, input);
    const FrameResource result = add(graph, frame, colour, depth);

    EffectRun run;
    run.size = size;
    graph.addPass({"test.read-colour", "", ""}, [&](FrameGraph::Builder& builder) {
        builder.read(result);
        builder.sideEffect();
        return [&run, result, size](const FrameGraph::Resources& r) {
            run.rgba = test::readTexels(r.texture(result), size, 4);
        };
    });
    graph.compile();
    GlFrameGraphBackend backend;
    {
        const ReversedZScope reversed;
        graph.execute(backend);
    }
    run.passes = graph.executedPasses(backend);
    return run;
}

AddEffect ambientOcclusion(float strength, int samples, float radiusUm) {
    return [=](FrameGraph& graph, const EffectFrame& frame, FrameResource c, FrameResource d) {
        return addAmbientOcclusion(graph, frame, c, d, strength, samples, radiusUm);
    };
}
AddEffect depthOfField(float strength, int samples, float focusUm) {
    return [=](FrameGraph& graph, const EffectFrame& frame, FrameResource c, FrameResource d) {
        return addDepthOfField(graph, frame, c, d, strength, samples, focusUm);
    };
}
AddEffect fog(float density, glm::vec3 colour) {
    return [=](FrameGraph& graph, const EffectFrame& frame, FrameResource c, FrameResource d) {
        return addFog(graph, frame, c, d, {density, colour});
    };
}

bool allFinite(const EffectRun& run) {
    return std::all_of(run.rgba.begin(), run.rgba.end(), [](float v) { return std::isfinite(v); });
}

// Background pixels come out exactly as they went in.
void expectBackgroundCopied(const Composite& input, const EffectRun& run) {
    int checked = 0;
    for (int y = 0; y < input.size.height; ++y) {
        for (int x = 0; x < input.size.width; ++x) {
            if (input.depth[input.index(x, y)] == EMPTY_DEPTH) {
                ASSERT_EQ(run.at(x, y), input.at(x, y)) << "background pixel " << x << "," << y;
                ++checked;
            }
        }
    }
    EXPECT_GT(checked, 0);
}

std::vector<std::string> passNames(const EffectRun& run) {
    std::vector<std::string> names;
    for (const auto& pass : run.passes) {
        names.push_back(pass.info.name + (pass.info.effect.empty() ? "" : "@" + pass.info.effect));
    }
    return names;
}

// --- scenes ---------------------------------------------------------------

const glm::vec4 GREY{0.5f, 0.5f, 0.5f, 1.0f};

// A floor facing the camera at the target's depth with a 4 µm high box on
// its middle, inside an 8 px background border. At 128 px one pixel is
// about 0.57 µm on the floor.
constexpr int AO_SIZE = 128;
constexpr int BOX_FROM = 48;
constexpr int BOX_TO = 80; // exclusive
constexpr float BOX_HEIGHT = 4.0f;
constexpr float AO_RADIUS = 8.0f;

Composite floorWithBox() {
    Composite scene({AO_SIZE, AO_SIZE});
    for (int y = 8; y < AO_SIZE - 8; ++y) {
        for (int x = 8; x < AO_SIZE - 8; ++x) {
            const bool box = x >= BOX_FROM && x < BOX_TO && y >= BOX_FROM && y < BOX_TO;
            scene.set(x, y, GREY, box ? EYE_DISTANCE - BOX_HEIGHT : EYE_DISTANCE);
        }
    }
    return scene;
}

// The depth along the view axis of the plane through the camera target
// tilted by `tiltDeg` about the x axis, seen through pixel (x, y).
float tiltedPlaneDepth(Extent size, int x, int y, float tiltDeg) {
    (void)x; // the plane is tilted about x: depth varies with rows only
    const float tanHalf = std::tan(glm::radians(FOV_DEG) * 0.5f);
    const float ndcY =
        1.0f - 2.0f * (static_cast<float>(y) + 0.5f) / static_cast<float>(size.height);
    const float s = std::sin(glm::radians(tiltDeg));
    const float c = std::cos(glm::radians(tiltDeg));
    // Ray (.., ndcY tanHalf, -1) t meets n . p = -EYE_DISTANCE c with n = (0, s, c).
    return EYE_DISTANCE * c / (c - s * ndcY * tanHalf);
}

float darkening(const Composite& input, const EffectRun& run, int x, int y) {
    return 1.0f - run.at(x, y).r / input.at(x, y).r;
}

double meanAbsDifference(const EffectRun& a, const EffectRun& b) {
    double sum = 0.0;
    for (std::size_t i = 0; i < a.rgba.size(); ++i) {
        sum += std::abs(static_cast<double>(a.rgba[i]) - static_cast<double>(b.rgba[i]));
    }
    return sum / static_cast<double>(a.rgba.size());
}

// --- ambient occlusion ----------------------------------------------------

TEST_F(ScreenSpaceEffectsGLTest, AmbientOcclusionDarkensTheCreaseBesideABoxAndNotTheOpenFloor) {
    ResourceManager resources(projectShaders());
    const Composite scene = floorWithBox();
    const FrameView view = cameraView(scene.size);
    const EffectRun run = runEffect(resources, scene, view, ambientOcclusion(1.0f, 16, AO_RADIUS));
    ASSERT_TRUE(allFinite(run));

    const float crease = darkening(scene, run, BOX_FROM - 2, 64);
    const float corner = darkening(scene, run, BOX_FROM - 2, BOX_FROM - 2);
    const float open = darkening(scene, run, 20, 64);          // 28 px (16 µm) from the box
    const float boxTop = darkening(scene, run, 64, 64);        // flat, nothing above it
    const float boxEdge = darkening(scene, run, BOX_FROM, 64); // convex: the floor is below
    EXPECT_GT(crease, 0.05f) << "the floor next to the box is enclosed on one side";
    EXPECT_GT(corner, 0.05f);
    EXPECT_EQ(open, 0.0f);
    EXPECT_EQ(boxTop, 0.0f);
    EXPECT_LT(boxEdge, 0.01f) << "no AO leaks from the floor onto the box across the step";
    EXPECT_LE(crease, 1.0f);
    // Darkening scales rgb only.
    EXPECT_EQ(run.at(BOX_FROM - 2, 64).a, 1.0f);
    EXPECT_FLOAT_EQ(run.at(BOX_FROM - 2, 64).r, run.at(BOX_FROM - 2, 64).b);
    expectBackgroundCopied(scene, run);
}

TEST_F(ScreenSpaceEffectsGLTest, AmbientOcclusionGrowsLinearlyWithStrength) {
    ResourceManager resources(projectShaders());
    const Composite scene = floorWithBox();
    const FrameView view = cameraView(scene.size);
    const EffectRun half = runEffect(resources, scene, view, ambientOcclusion(0.5f, 16, AO_RADIUS));
    const EffectRun full = runEffect(resources, scene, view, ambientOcclusion(1.0f, 16, AO_RADIUS));
    const float halfCrease = darkening(scene, half, BOX_FROM - 2, 64);
    const float fullCrease = darkening(scene, full, BOX_FROM - 2, 64);
    EXPECT_GT(halfCrease, 0.0f);
    EXPECT_GT(fullCrease, halfCrease);
    EXPECT_NEAR(fullCrease, 2.0f * halfCrease, 2e-3f) << "rgb * (1 - strength * obscurance)";
}

TEST_F(ScreenSpaceEffectsGLTest, AmbientOcclusionConvergesAsSamplesGrow) {
    ResourceManager resources(projectShaders());
    const Composite scene = floorWithBox();
    const FrameView view = cameraView(scene.size);
    std::vector<EffectRun> runs;
    for (int samples : {4, 8, 32, 64}) {
        runs.push_back(
            runEffect(resources, scene, view, ambientOcclusion(1.0f, samples, AO_RADIUS)));
    }
    const double coarse = meanAbsDifference(runs[0], runs[1]);
    const double fine = meanAbsDifference(runs[2], runs[3]);
    EXPECT_GT(coarse, 0.0);
    EXPECT_LT(fine, coarse) << "32 vs 64 samples: " << fine << ", 4 vs 8: " << coarse;
}

TEST_F(ScreenSpaceEffectsGLTest, AmbientOcclusionLeavesAFlatPlaneAlone) {
    ResourceManager resources(projectShaders());
    const Extent size{96, 64};
    const FrameView view = cameraView(size);
    Composite facing(size);
    Composite tilted(size);
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            facing.set(x, y, GREY, EYE_DISTANCE);
            tilted.set(x, y, GREY, tiltedPlaneDepth(size, x, y, 60.0f));
        }
    }
    for (const Composite* plane : {&facing, &tilted}) {
        const EffectRun run = runEffect(resources, *plane, view, ambientOcclusion(1.0f, 64, 8.0f));
        float worst = 0.0f;
        for (int y = 0; y < size.height; ++y) {
            for (int x = 0; x < size.width; ++x) {
                worst = std::max(worst, darkening(*plane, run, x, y));
            }
        }
        // Rebuilt positions of a plane deviate from it by float rounding
        // only, which the shader's 0.05 cosine bias absorbs: exactly none.
        EXPECT_EQ(worst, 0.0f) << (plane == &facing ? "facing" : "tilted by 60 degrees");
    }
}

TEST_F(ScreenSpaceEffectsGLTest, AmbientOcclusionAddsItsTwoPasses) {
    ResourceManager resources(projectShaders());
    const Composite scene = floorWithBox();
    const EffectRun run =
        runEffect(resources, scene, cameraView(scene.size), ambientOcclusion(1.0f, 8, AO_RADIUS));
    EXPECT_EQ(passNames(run),
              (std::vector<std::string>{
                  "colour", "depth", "effects.ambient_occlusion@ambient_occlusion",
                  "effects.ambient_occlusion.blur@ambient_occlusion", "test.read-colour"}));
}

TEST_F(ScreenSpaceEffectsGLTest, AmbientOcclusionWithAZeroRadiusChangesNothing) {
    ResourceManager resources(projectShaders());
    const Composite scene = floorWithBox();
    const EffectRun run =
        runEffect(resources, scene, cameraView(scene.size), ambientOcclusion(1.0f, 8, 0.0f));
    EXPECT_EQ(run.rgba, scene.colour);
}

// --- depth of field -------------------------------------------------------

constexpr int DOF_SIZE = 256; // the circle of confusion at infinity is 256 / 48 = 5.3 px
constexpr float FAR_DEPTH = 200.0f;
constexpr float NEAR_DEPTH = 50.0f;
const glm::vec4 RED{0.75f, 0.0f, 0.0f, 1.0f}; // exact in half floats, as all test colours

// A 2 px checkerboard of white and blue at `depth` over the whole frame.
Composite checkerboard(float depth) {
    Composite scene({DOF_SIZE, DOF_SIZE});
    for (int y = 0; y < DOF_SIZE; ++y) {
        for (int x = 0; x < DOF_SIZE; ++x) {
            const bool white = ((x / 2) + (y / 2)) % 2 == 0;
            scene.set(x, y, white ? glm::vec4(1.0f) : glm::vec4(0.0f, 0.0f, 1.0f, 1.0f), depth);
        }
    }
    return scene;
}

// The far checkerboard with a red square at NEAR_DEPTH over its left half.
constexpr int SQUARE_TO = 128; // exclusive right edge
Composite squareOverCheckerboard() {
    Composite scene = checkerboard(FAR_DEPTH);
    for (int y = 64; y < 192; ++y) {
        for (int x = 32; x < SQUARE_TO; ++x) {
            scene.set(x, y, RED, NEAR_DEPTH);
        }
    }
    return scene;
}

// Standard deviation of the red channel over the central 64x64 pixels.
double contrast(const EffectRun& run, int fromX = 96) {
    double sum = 0.0;
    double squares = 0.0;
    int count = 0;
    for (int y = 96; y < 160; ++y) {
        for (int x = fromX; x < fromX + 64; ++x) {
            const auto r = static_cast<double>(run.at(x, y).r);
            sum += r;
            squares += r * r;
            ++count;
        }
    }
    const double mean = sum / count;
    return std::sqrt(std::max(0.0, squares / count - mean * mean));
}

TEST_F(ScreenSpaceEffectsGLTest, DepthOfFieldKeepsTheFocusDepthSharp) {
    ResourceManager resources(projectShaders());
    const Composite scene = checkerboard(EYE_DISTANCE);
    const FrameView view = cameraView(scene.size);
    // focusUm 0: the distance to frame.focusUm, the camera target at EYE_DISTANCE.
    for (float focus : {0.0f, EYE_DISTANCE}) {
        const EffectRun run = runEffect(resources, scene, view, depthOfField(1.0f, 64, focus));
        float worst = 0.0f;
        for (std::size_t i = 0; i < run.rgba.size(); ++i) {
            worst = std::max(worst, std::abs(run.rgba[i] - scene.colour[i]));
        }
        EXPECT_LT(worst, 1e-3f) << "focus " << focus;
    }
}

TEST_F(ScreenSpaceEffectsGLTest, DepthOfFieldBlursAFarCheckerboardMoreWithStrength) {
    ResourceManager resources(projectShaders());
    const Composite scene = checkerboard(FAR_DEPTH);
    const FrameView view = cameraView(scene.size);
    const double sharp =
        contrast(runEffect(resources, scene, view, depthOfField(1.0f, 32, FAR_DEPTH)));
    const double light =
        contrast(runEffect(resources, scene, view, depthOfField(0.25f, 32, NEAR_DEPTH)));
    const double heavy =
        contrast(runEffect(resources, scene, view, depthOfField(1.0f, 32, NEAR_DEPTH)));
    EXPECT_NEAR(sharp, 0.5, 1e-3) << "in focus: half white, half blue";
    EXPECT_LT(light, 0.8 * sharp);
    EXPECT_LT(heavy, 0.5 * light);
}

TEST_F(ScreenSpaceEffectsGLTest, DepthOfFieldKeepsASharpNearEdgeOverABlurredBackground) {
    ResourceManager resources(projectShaders());
    const Composite scene = squareOverCheckerboard();
    const EffectRun run =
        runEffect(resources, scene, cameraView(scene.size), depthOfField(1.0f, 64, NEAR_DEPTH));
    EXPECT_LT(contrast(run, 160), 0.2) << "the far checkerboard is blurred";
    for (int y = 80; y < 176; ++y) {
        // Just inside the edge: no background blurred over the square.
        const glm::vec4 inside = run.at(SQUARE_TO - 1, y);
        EXPECT_NEAR(inside.r, RED.r, 2e-3f) << y;
        EXPECT_NEAR(inside.b, 0.0f, 2e-3f) << y;
        // Outside, as far as the background's own circle of confusion (5.3
        // px) reaches: no red smeared from the sharp square onto it.
        for (int dx = 0; dx < 8; ++dx) {
            const glm::vec4 outside = run.at(SQUARE_TO + dx, y);
            EXPECT_LT(outside.r - outside.g, 0.02f) << dx << "," << y;
        }
    }
}

TEST_F(ScreenSpaceEffectsGLTest, DepthOfFieldSpreadsABlurredNearEdgeSoftlyOverASharpBackground) {
    ResourceManager resources(projectShaders());
    const Composite scene = squareOverCheckerboard();
    const EffectRun run =
        runEffect(resources, scene, cameraView(scene.size), depthOfField(1.0f, 64, FAR_DEPTH));
    // The square's circle of confusion is the full 5.3 px: red fades out
    // over a few pixels beyond its edge instead of stopping at it.
    std::vector<double> red;
    for (int dx = 0; dx < 7; ++dx) {
        double sum = 0.0;
        for (int y = 96; y < 160; ++y) {
            const glm::vec4 c = run.at(SQUARE_TO + dx, y);
            sum += static_cast<double>(c.r - c.g); // red over the white/blue checkerboard
        }
        red.push_back(sum / 64.0);
    }
    EXPECT_GT(red[0], 0.1);
    EXPECT_LT(red[0], 0.6);
    for (std::size_t i = 1; i < red.size(); ++i) {
        EXPECT_LE(red[i], red[i - 1] + 1e-3) << "red fades out with distance from the edge";
    }
    EXPECT_LT(red[6], 0.01) << "and is gone beyond the circle of confusion";
    // Far from the square the in-focus background stays sharp.
    EXPECT_NEAR(contrast(run, 176), 0.5, 1e-3);
}

// Pixels of row 128 strictly between the two sides of the vertical
// white/black edge at x = 128: the width the blur spread the edge over.
int edgeWidth(const EffectRun& run) {
    int width = 0;
    for (int x = 96; x < 160; ++x) {
        const float r = run.at(x, 128).r;
        width += r > 0.02f && r < 0.98f ? 1 : 0;
    }
    return width;
}

TEST_F(ScreenSpaceEffectsGLTest, DepthOfFieldWidensAnOutOfFocusEdgeWithStrength) {
    ResourceManager resources(projectShaders());
    Composite scene({DOF_SIZE, DOF_SIZE});
    for (int y = 0; y < DOF_SIZE; ++y) {
        for (int x = 0; x < DOF_SIZE; ++x) {
            scene.set(x, y, x < 128 ? glm::vec4(1.0f) : glm::vec4(0.0f, 0.0f, 0.0f, 1.0f),
                      NEAR_DEPTH);
        }
    }
    const FrameView view = cameraView(scene.size);
    EXPECT_EQ(edgeWidth(runEffect(resources, scene, view, depthOfField(1.0f, 64, NEAR_DEPTH))), 0)
        << "in focus the edge stays a step";
    // Focused at FAR_DEPTH the plane's circle of confusion is the full
    // strength * 5.3 px (|50 - 200| / 50 > 1 is clamped).
    std::vector<int> widths;
    for (float strength : {0.25f, 0.5f, 1.0f}) {
        widths.push_back(
            edgeWidth(runEffect(resources, scene, view, depthOfField(strength, 64, FAR_DEPTH))));
    }
    EXPECT_GT(widths[0], 0);
    EXPECT_GT(widths[1], widths[0]);
    EXPECT_GT(widths[2], widths[1]);
    // A disk of radius 5.3 px spreads the edge over its diameter, no further.
    EXPECT_GE(widths[2], 8);
    EXPECT_LE(widths[2], 12);
}

TEST_F(ScreenSpaceEffectsGLTest, DepthOfFieldWithOneSampleIsFinite) {
    ResourceManager resources(projectShaders());
    Composite scene = squareOverCheckerboard();
    for (int x = 0; x < DOF_SIZE; ++x) {
        scene.set(x, 0, BACKGROUND, EMPTY_DEPTH);
    }
    const EffectRun run =
        runEffect(resources, scene, cameraView(scene.size), depthOfField(1.0f, 1, NEAR_DEPTH));
    EXPECT_TRUE(allFinite(run));
    EXPECT_NEAR(run.at(64, 128).r, RED.r, 2e-3f);
}

TEST_F(ScreenSpaceEffectsGLTest, DepthOfFieldAddsItsPass) {
    ResourceManager resources(projectShaders());
    const Composite scene = checkerboard(FAR_DEPTH);
    const EffectRun run =
        runEffect(resources, scene, cameraView(scene.size), depthOfField(0.5f, 8, 0.0f));
    EXPECT_EQ(passNames(run),
              (std::vector<std::string>{"colour", "depth", "effects.depth_of_field@depth_of_field",
                                        "test.read-colour"}));
}

// --- fog ------------------------------------------------------------------

// Columns from the near plane (x = 0) to the far one (x = 63) of a grey
// surface; the last rows are background.
constexpr DepthRange FOG_RANGE{10.0f, 300.0f};
const glm::vec3 FOG_COLOUR{1.0f, 1.0f, 1.0f};
const glm::vec4 FOG_SURFACE{0.25f, 0.25f, 0.25f, 1.0f};

Composite depthRamp() {
    Composite scene({64, 8});
    for (int y = 0; y < 6; ++y) {
        for (int x = 0; x < 64; ++x) {
            const float t = static_cast<float>(x) / 63.0f;
            scene.set(x, y, y == 5 ? 0.5f * FOG_SURFACE : FOG_SURFACE,
                      FOG_RANGE.nearPlane + t * (FOG_RANGE.farPlane - FOG_RANGE.nearPlane));
        }
    }
    return scene;
}

// The fog fraction f at (x, y) from rgb' = rgb (1 - f) + fog f for alpha 1.
float fogFraction(const EffectRun& run, int x, int y) {
    return (run.at(x, y).r - FOG_SURFACE.r) / (FOG_COLOUR.r - FOG_SURFACE.r);
}

TEST_F(ScreenSpaceEffectsGLTest, FogGrowsWithDepthFromNoneAtTheNearPlane) {
    ResourceManager resources(projectShaders());
    const Composite scene = depthRamp();
    const EffectRun run =
        runEffect(resources, scene, cameraView(scene.size, FOG_RANGE), fog(1.0f, FOG_COLOUR));
    EXPECT_EQ(run.at(0, 0), scene.at(0, 0)) << "no fog at the near plane";
    for (int x = 1; x < 64; ++x) {
        EXPECT_GT(fogFraction(run, x, 0), fogFraction(run, x - 1, 0)) << x;
    }
    EXPECT_NEAR(fogFraction(run, 63, 0), 1.0f - std::exp(-3.0f), 2e-3f)
        << "density 1 is an optical depth of 3 at the far plane";
    // Premultiplied: a half-covered pixel gets half the fog colour.
    const glm::vec4 half = run.at(40, 5);
    const float f = fogFraction(run, 40, 0);
    EXPECT_NEAR(half.r, 0.5f * FOG_SURFACE.r * (1.0f - f) + 0.5f * FOG_COLOUR.r * f, 2e-3f);
    EXPECT_EQ(half.a, 0.5f);
    expectBackgroundCopied(scene, run);
}

TEST_F(ScreenSpaceEffectsGLTest, FogDensityScalesTheOpticalDepth) {
    ResourceManager resources(projectShaders());
    const Composite scene = depthRamp();
    const FrameView view = cameraView(scene.size, FOG_RANGE);
    const EffectRun half = runEffect(resources, scene, view, fog(0.5f, FOG_COLOUR));
    const EffectRun full = runEffect(resources, scene, view, fog(1.0f, FOG_COLOUR));
    for (int x : {16, 32, 48}) {
        // 1 - f = exp(-density tau t): the log of the clear part doubles.
        const double clearHalf = std::log(1.0 - static_cast<double>(fogFraction(half, x, 0)));
        const double clearFull = std::log(1.0 - static_cast<double>(fogFraction(full, x, 0)));
        EXPECT_NEAR(clearFull / clearHalf, 2.0, 0.02) << x;
    }
}

TEST_F(ScreenSpaceEffectsGLTest, FogAddsItsPass) {
    ResourceManager resources(projectShaders());
    const Composite scene = depthRamp();
    const EffectRun run =
        runEffect(resources, scene, cameraView(scene.size, FOG_RANGE), fog(0.3f, FOG_COLOUR));
    EXPECT_EQ(passNames(run),
              (std::vector<std::string>{"colour", "depth", "effects.fog@fog", "test.read-colour"}));
}

// --- fused steps ---------------------------------------------------------

TEST_F(ScreenSpaceEffectsGLTest, FogFusedIntoTheOcclusionBlurEqualsTheFogPassAfterIt) {
    ResourceManager resources(projectShaders());
    const Composite scene = floorWithBox();
    const FrameView view = cameraView(scene.size);
    const FogSettings fogSettings{0.6f, {0.6f, 0.7f, 0.9f}};
    const EffectRun separate = runEffect(
        resources, scene, view,
        [&](FrameGraph& graph, const EffectFrame& frame, FrameResource c, FrameResource d) {
            c = addAmbientOcclusion(graph, frame, c, d, 1.0f, 16, AO_RADIUS);
            return addFog(graph, frame, c, d, fogSettings);
        });
    const EffectRun fused = runEffect(
        resources, scene, view,
        [&](FrameGraph& graph, const EffectFrame& frame, FrameResource c, FrameResource d) {
            return addAmbientOcclusion(graph, frame, c, d, 1.0f, 16, AO_RADIUS, fogSettings);
        });
    EXPECT_EQ(passNames(fused),
              (std::vector<std::string>{
                  "colour", "depth", "effects.ambient_occlusion@ambient_occlusion",
                  "effects.ambient_occlusion.blur+fog@ambient_occlusion+fog", "test.read-colour"}));
    double largest = 0.0;
    for (std::size_t i = 0; i < separate.rgba.size(); ++i) {
        largest = std::max(largest, std::abs(static_cast<double>(separate.rgba[i]) -
                                             static_cast<double>(fused.rgba[i])));
    }
    // The separate chain rounds the occluded colour to half floats between.
    EXPECT_LT(largest, 2.0e-3);
    EXPECT_NE(fused.at(BOX_FROM - 2, AO_SIZE / 2), scene.at(BOX_FROM - 2, AO_SIZE / 2))
        << "occluded and fogged";
}

// The frame presented after `add`, which presents it itself when handed the
// target (and returns no colour) or returns the colour for a present pass.
struct Presented {
    std::vector<std::uint8_t> rgba;
    std::vector<std::string> passes;
};
using AddPresentedEffect = std::function<FrameResource(
    FrameGraph&, const EffectFrame&, FrameResource, FrameResource, std::optional<PresentTarget>)>;

Presented present(ResourceManager& resources, const Composite& input, const FrameView& view,
                  const AddPresentedEffect& add, bool fused) {
    const Extent size = input.size;
    resources.setOutputSize(size);
    const RenderTarget& output =
        resources.renderTarget("test/presented", {{TextureFormat::RGBA8}, std::nullopt, 1.0f});
    FrameGraph graph;
    const EffectFrame frame{view, size, resources, glm::vec3(0.0f)};
    const auto [colour, depth] = uploadComposite(graph, input);
    const PresentTarget target{
        graph.importTexture("output", {size, TextureFormat::RGBA8}, output.colour(0).id()),
        {0.2f, 0.3f, 0.5f}};
    const FrameResource result =
        add(graph, frame, colour, depth, fused ? std::optional(target) : std::nullopt);
    if (fused) {
        EXPECT_FALSE(result.valid()) << "a pass that presents returns no colour";
    } else {
        addPresentPass(graph, resources, result, target);
    }
    graph.compile();
    GlFrameGraphBackend backend;
    {
        const ReversedZScope reversed;
        graph.execute(backend);
    }
    Presented presented;
    for (const auto& pass : graph.executedPasses(backend)) {
        presented.passes.push_back(pass.info.name);
    }
    presented.rgba.resize(input.pixels() * 4);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glGetTextureImage(output.colour(0).id(), 0, GL_RGBA, GL_UNSIGNED_BYTE,
                      static_cast<GLsizei>(presented.rgba.size()), presented.rgba.data());
    return presented;
}

TEST_F(ScreenSpaceEffectsGLTest, TheLastEffectPresentsTheFrameAsThePresentPassWould) {
    ResourceManager resources(projectShaders());
    const Composite scene = floorWithBox();
    const FrameView view = cameraView(scene.size);
    const FogSettings fogSettings{0.5f, {0.6f, 0.7f, 0.9f}};
    struct Case {
        const char* last; // the pass that presents when fused
        AddPresentedEffect add;
    };
    const std::vector<Case> cases{
        {"effects.ambient_occlusion.blur+fog+present",
         [&](FrameGraph& g, const EffectFrame& f, FrameResource c, FrameResource d,
             std::optional<PresentTarget> p) {
             return addAmbientOcclusion(g, f, c, d, 0.8f, 16, AO_RADIUS, fogSettings, p);
         }},
        {"effects.ambient_occlusion.blur+present",
         [&](FrameGraph& g, const EffectFrame& f, FrameResource c, FrameResource d,
             std::optional<PresentTarget> p) {
             return addAmbientOcclusion(g, f, c, d, 0.8f, 16, AO_RADIUS, std::nullopt, p);
         }},
        {"effects.fog+present",
         [&](FrameGraph& g, const EffectFrame& f, FrameResource c, FrameResource d,
             std::optional<PresentTarget> p) {
             return addFog(g, f, c, d, fogSettings, p);
         }},
        {"effects.depth_of_field+present",
         [&](FrameGraph& g, const EffectFrame& f, FrameResource c, FrameResource d,
             std::optional<PresentTarget> p) {
             return addDepthOfField(g, f, c, d, 1.0f, 16, 0.0f, p);
         }},
    };
    for (const Case& c : cases) {
        const Presented separate = present(resources, scene, view, c.add, false);
        const Presented fused = present(resources, scene, view, c.add, true);
        ASSERT_FALSE(fused.passes.empty());
        EXPECT_EQ(fused.passes.back(), c.last);
        EXPECT_EQ(separate.passes.back(), "present");
        EXPECT_EQ(fused.passes.size() + 1, separate.passes.size()) << c.last;
        int largest = 0;
        for (std::size_t i = 0; i < fused.rgba.size(); ++i) {
            largest = std::max(largest, std::abs(int(fused.rgba[i]) - int(separate.rgba[i])));
        }
        // Only the half-float rounding of the colour between the passes.
        EXPECT_LE(largest, 1) << c.last;
    }
}

// --- all of them ----------------------------------------------------------

AddEffect allEffects(int samples) {
    return [=](FrameGraph& graph, const EffectFrame& frame, FrameResource c, FrameResource d) {
        c = addAmbientOcclusion(graph, frame, c, d, 1.0f, samples, 5.0f);
        c = addFog(graph, frame, c, d, {1.0f, {0.6f, 0.7f, 0.9f}});
        return addDepthOfField(graph, frame, c, d, 1.0f, samples, 0.0f);
    };
}

// Steps of every size: neighbours alternate between depths decades apart,
// with background in between.
Composite extremeDepths(Extent size, DepthRange range) {
    Composite scene(size);
    const float decades = std::log10(range.farPlane / range.nearPlane);
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            const int i = x + y;
            if (i % 7 == 3) {
                continue; // background
            }
            const float t = static_cast<float>((i * 37) % 101) / 100.0f;
            scene.set(x, y, glm::vec4(0.3f, 0.6f, 0.9f, 1.0f),
                      range.nearPlane * std::pow(10.0f, t * decades));
        }
    }
    return scene;
}

TEST_F(ScreenSpaceEffectsGLTest, ChainedEffectsStayFiniteOnExtremeFramesAndDepths) {
    ResourceManager resources(projectShaders());
    const DepthRange range{1e-4f, 1e6f};
    for (const Extent size : {Extent{1, 4096}, Extent{4096, 1}, Extent{64, 64}}) {
        for (int samples : {1, 64}) {
            const Composite scene = extremeDepths(size, range);
            const EffectRun run =
                runEffect(resources, scene, cameraView(size, range), allEffects(samples));
            EXPECT_TRUE(allFinite(run)) << size.width << "x" << size.height << ", " << samples;
            for (std::size_t i = 0; i < scene.pixels(); ++i) {
                const float alpha = run.rgba[i * 4 + 3];
                ASSERT_GE(alpha, 0.0f);
                ASSERT_LE(alpha, 1.0f);
            }
        }
    }
}

TEST_F(ScreenSpaceEffectsGLTest, EffectsLeaveAnEmptyCompositeAsItIs) {
    ResourceManager resources(projectShaders());
    const Composite scene({48, 32}); // EMPTY_DEPTH everywhere
    const FrameView view = cameraView(scene.size);
    EXPECT_EQ(runEffect(resources, scene, view, ambientOcclusion(1.0f, 64, AO_RADIUS)).rgba,
              scene.colour);
    EXPECT_EQ(runEffect(resources, scene, view, fog(1.0f, FOG_COLOUR)).rgba, scene.colour);
    // Depth of field blurs the background like anything infinitely far, but
    // a uniform background blurs into itself.
    for (const AddEffect& add : {depthOfField(1.0f, 64, 0.0f), allEffects(64)}) {
        const EffectRun run = runEffect(resources, scene, view, add);
        ASSERT_TRUE(allFinite(run));
        for (std::size_t i = 0; i < run.rgba.size(); ++i) {
            ASSERT_NEAR(run.rgba[i], scene.colour[i], 1e-3f) << i;
        }
    }
}

TEST_F(ScreenSpaceEffectsGLTest, ChainedEffectsStayFiniteWithTheCameraInside) {
    // Inside a cell the nearest surfaces touch the eye: depths from 1e-7 µm
    // (in front of the near plane) up, with background in between.
    ResourceManager resources(projectShaders());
    const Extent size{64, 48};
    Composite scene(size);
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            if ((x + 2 * y) % 5 == 0) {
                continue;
            }
            const float t = static_cast<float>((x * 13 + y * 7) % 29) / 28.0f;
            scene.set(x, y, glm::vec4(0.5f, 0.25f, 0.75f, 1.0f), 1e-7f * std::pow(1e6f, t));
        }
    }
    for (const DepthRange range : {DepthRange{1e-4f, 1e6f}, DepthRange{10.0f, 300.0f}}) {
        for (int samples : {1, 16, 64}) {
            const EffectRun run =
                runEffect(resources, scene, cameraView(size, range), allEffects(samples));
            EXPECT_TRUE(allFinite(run)) << range.nearPlane << ", " << samples;
            for (std::size_t i = 0; i < scene.pixels(); ++i) {
                ASSERT_GE(run.rgba[i * 4 + 3], 0.0f);
                ASSERT_LE(run.rgba[i * 4 + 3], 1.0f);
            }
        }
    }
}

TEST_F(ScreenSpaceEffectsGLTest, ChainedEffectsGiveTheSameBytesTwice) {
    ResourceManager resources(projectShaders());
    const Composite scene = squareOverCheckerboard();
    const FrameView view = cameraView(scene.size);
    const EffectRun first = runEffect(resources, scene, view, allEffects(16));
    const EffectRun second = runEffect(resources, scene, view, allEffects(16));
    EXPECT_EQ(first.rgba, second.rgba);
}

} // namespace
} // namespace marion
