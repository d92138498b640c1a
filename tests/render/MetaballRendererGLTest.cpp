// The metaball renderer of fibre layers (paper §5.2): impostor spheres that
// match an analytic ray cast, a trilateral blur that melts one fibre's
// spheres but keeps separate fibres and a fibre's far-apart parts apart,
// and finite, deterministic output for degenerate input.
#include "GlTest.h"
#include "LayerTestHarness.h"

#include <marion/data/FibreSet.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/Camera.h>
#include <marion/render/GpuFibres.h>
#include <marion/render/MetaballRenderer.h>
#include <marion/render/SphereRuns.h>

#include <glm/geometric.hpp>
#include <glm/gtc/constants.hpp>
#include <glm/trigonometric.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <string>
#include <vector>

namespace marion {
namespace {

using MetaballRendererGLTest = test::GLTest;
using GpuFibresGLTest = test::GLTest;

const glm::vec3 BACKGROUND{0.0f, 0.0f, 0.0f};

FrameView viewOf(const Camera& camera, Extent size, DepthRange range = {0.1f, 100.0f}) {
    return makeReversedZFrameView(
        camera, static_cast<float>(size.width) / static_cast<float>(size.height), range);
}

test::LayerRender renderFibres(ResourceManager& resources, Extent size, const FrameView& view,
                               const FibreSet& fibres, const FibreStyle& style,
                               const std::string& key) {
    return test::renderLayer(
        resources, size, view,
        [&](FrameGraph& graph, const LayerFrame& frame) {
            return MetaballRenderer::addPasses(graph, frame, "fibres", key, fibres, style);
        },
        BACKGROUND);
}

FibreSet oneSphere(glm::vec3 centre) {
    FibreSet set;
    const std::vector<glm::vec3> points{centre};
    set.addFibre(1, points);
    return set;
}

struct Sphere {
    glm::vec3 centre; // world
    float radius;
};

// The CPU reference: the ray through pixel (x, y) (row 0 at the top) against
// every sphere, in double precision.
struct RayCast {
    bool inside = false; // well inside some sphere's silhouette (< 98 % of its radius)
    bool outside = true; // well outside every silhouette (> 102 %)
    double depth = std::numeric_limits<double>::infinity(); // nearest hit, eye depth in µm
};

RayCast rayCast(const std::vector<Sphere>& spheres, const FrameView& view, Extent size, int x,
                int y) {
    const double ndcX = (x + 0.5) / size.width * 2.0 - 1.0;
    const double ndcY = 1.0 - (y + 0.5) / size.height * 2.0;
    const glm::dmat4 p(view.projection);
    glm::dvec3 d((ndcX + p[2][0]) / p[0][0], (ndcY + p[2][1]) / p[1][1], -1.0);
    d = glm::normalize(d);
    RayCast result;
    for (const Sphere& sphere : spheres) {
        const glm::dvec3 c(view.view * glm::vec4(sphere.centre, 1.0f));
        const double b = glm::dot(c, d);
        const double offset = glm::length(c - b * d);
        const auto r = static_cast<double>(sphere.radius);
        if (offset < 0.98 * r) {
            result.inside = true;
        }
        if (offset < 1.02 * r) {
            result.outside = false;
        }
        if (offset < r) {
            const double t = b - std::sqrt(r * r - offset * offset);
            const double depth = -t * d.z;
            if (depth >= static_cast<double>(view.depth.nearPlane)) {
                result.depth = std::min(result.depth, depth);
            }
        }
    }
    return result;
}

// Every pixel well inside a sphere is covered at the ray-cast depth (to a
// relative `tolerance`), every pixel well outside all spheres is empty, and
// every depth is finite. Returns the number of covered pixels.
int expectMatchesRayCast(const test::LayerRender& render, const std::vector<Sphere>& spheres,
                         const FrameView& view, Extent size, double tolerance = 1.0e-4) {
    int covered = 0;
    int mismatches = 0;
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            const float stored = render.depthAt(x, y);
            const auto depth = static_cast<double>(stored);
            if (!std::isfinite(stored)) {
                ADD_FAILURE() << "depth at " << x << "," << y << " is not finite";
                return covered;
            }
            const RayCast expected = rayCast(spheres, view, size, x, y);
            const bool hit = stored != EMPTY_DEPTH;
            covered += hit ? 1 : 0;
            const bool wrong =
                (expected.inside && std::isfinite(expected.depth) &&
                 (!hit || std::abs(depth - expected.depth) > tolerance * expected.depth)) ||
                (expected.outside && hit);
            if (wrong && ++mismatches <= 5) {
                ADD_FAILURE() << "pixel " << x << "," << y << ": depth " << depth << ", ray cast "
                              << expected.depth << " (inside " << expected.inside << ", outside "
                              << expected.outside << ")";
            }
        }
    }
    EXPECT_EQ(mismatches, 0);
    return covered;
}

double srgbToLinear(std::uint8_t value) {
    const double c = value / 255.0;
    return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

// Linear luma (YIQ's Y, which the per-fibre hue turn keeps).
double luma(const test::LayerRender& render, int x, int y) {
    const std::uint8_t* p = render.image.view().pixel(x, y);
    return 0.299 * srgbToLinear(p[0]) + 0.587 * srgbToLinear(p[1]) + 0.114 * srgbToLinear(p[2]);
}

TEST_F(MetaballRendererGLTest, OneVertexFibreIsADiscOfTheProjectedRadiusAndFrontDepth) {
    ResourceManager resources(projectShaders());
    const Extent size{160, 120};
    const Camera camera{{0.0f, 0.0f, 6.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 30.0f};
    const FrameView view = viewOf(camera, size);
    FibreStyle style;
    style.sphereRadiusUm = 0.5f;
    const auto render =
        renderFibres(resources, size, view, oneSphere({0.0f, 0.0f, 0.0f}), style, "one");

    const int covered = expectMatchesRayCast(render, {{{0.0f, 0.0f, 0.0f}, 0.5f}}, view, size);
    // The silhouette's angular radius is asin(r / d).
    const double tanHalfFov = std::tan(glm::radians(15.0));
    const double radiusPx = std::tan(std::asin(0.5 / 6.0)) / tanHalfFov * size.height / 2.0;
    EXPECT_NEAR(covered, glm::pi<double>() * radiusPx * radiusPx,
                0.03 * glm::pi<double>() * radiusPx * radiusPx);
    EXPECT_NEAR(render.depthAt(80, 60), 6.0 - 0.5, 1.0e-3) << "the sphere's front";
    EXPECT_EQ(render.depthAt(80, 60 - static_cast<int>(radiusPx) - 2), EMPTY_DEPTH);
    EXPECT_EQ(render.depthAt(0, 0), EMPTY_DEPTH);
    const std::uint8_t* background = render.image.view().pixel(0, 0);
    EXPECT_EQ(background[0] + background[1] + background[2], 0);
    EXPECT_GT(render.image.view().pixel(80, 60)[1], 60) << "the fibre is shaded green";
}

TEST_F(MetaballRendererGLTest, OffAxisSpheresWithRadiiFormTheirUnionAsRayCast) {
    ResourceManager resources(projectShaders());
    const Extent size{160, 120};
    const Camera camera{{0.5f, 0.3f, 5.0f}, {0.2f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 35.0f};
    const FrameView view = viewOf(camera, size);
    // One fibre of three overlapping spheres of different radii, the middle
    // one in front, and a separate fibre off to the side.
    const std::vector<Sphere> spheres{{{-0.6f, 0.2f, 0.0f}, 0.35f},
                                      {{-0.2f, 0.1f, 0.4f}, 0.25f},
                                      {{0.2f, 0.0f, 0.0f}, 0.45f},
                                      {{1.4f, -0.6f, -0.5f}, 0.3f}};
    FibreSet set;
    std::vector<glm::vec3> points;
    std::vector<float> radii;
    for (std::size_t i = 0; i < 3; ++i) {
        points.push_back(spheres[i].centre);
        radii.push_back(spheres[i].radius);
    }
    set.addFibre(4, points, radii);
    const std::vector<glm::vec3> single{spheres[3].centre};
    const std::vector<float> singleRadius{spheres[3].radius};
    set.addFibre(9, single, singleRadius);
    FibreStyle style;
    style.sphereRadiusUm = 5.0f; // ignored: the set has radii

    const auto render = renderFibres(resources, size, view, set, style, "union");
    EXPECT_GT(expectMatchesRayCast(render, spheres, view, size), 1500);
}

// The impostors are drawn a run of spheres per quad (SphereRuns.h): a
// rectangle along the run where that is smaller than the box of its
// spheres. Runs in every screen direction, with spheres that overlap, that
// stand apart, that differ in radius and depth, and with a fibre's last
// vertex off the stride, must still be their spheres' union as ray-cast.
TEST_F(MetaballRendererGLTest, RunsOfSpheresInEveryDirectionFormTheirUnionAsRayCast) {
    ResourceManager resources(projectShaders());
    const Extent size{160, 120};
    const FrameView view =
        viewOf(Camera{{0.3f, -0.2f, 3.5f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 40.0f}, size);
    std::vector<Sphere> spheres;
    FibreSet set;
    for (std::uint32_t f = 0; f < 8; ++f) {
        const float angle = glm::pi<float>() * static_cast<float>(f) / 8.0f;
        const glm::vec3 direction{std::cos(angle), std::sin(angle), 0.4f * std::sin(3.0f * angle)};
        const glm::vec3 start = -1.2f * direction + glm::vec3(0.1f * static_cast<float>(f), 0.0f,
                                                              -0.3f * static_cast<float>(f));
        // Close spheres, then wider and wider gaps.
        std::vector<glm::vec3> points;
        std::vector<float> radii;
        float along = 0.0f;
        for (int i = 0; i < 11; ++i) {
            along += 0.03f * static_cast<float>(i * i) / 10.0f;
            points.push_back(start + along * direction);
            radii.push_back(0.06f +
                            0.1f * static_cast<float>((i * 7 + static_cast<int>(f)) % 5) / 4.0f);
            spheres.push_back({points.back(), radii.back()});
        }
        set.addFibre(f, points, radii);
    }
    FibreStyle style;
    style.blurRadiusPx = 0.0f;
    style.lodTolerancePx = 0.0f; // every sphere, so the union is the reference's
    const auto render = renderFibres(resources, size, view, set, style, "runs");
    const int covered = expectMatchesRayCast(render, spheres, view, size);
    RecordProperty("covered", covered);
    EXPECT_GT(covered, 2000);
}

// Two parallel fibres whose tubes overlap, so the visible surface has a
// crease where they meet (at the centre column). As one fibre the blur
// smooths the crease; as two it must keep it.
TEST_F(MetaballRendererGLTest, BlurKeepsTheSeamBetweenSeparateFibres) {
    ResourceManager resources(projectShaders());
    const Extent size{128, 128};
    const Camera camera{{0.0f, 0.0f, 8.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 20.0f};
    const FrameView view = viewOf(camera, size);
    const auto tubes = [](std::uint32_t leftId, std::uint32_t rightId) {
        FibreSet set;
        for (const float x : {-0.1f, 0.1f}) {
            std::vector<glm::vec3> points;
            for (int i = 0; i <= 60; ++i) {
                points.emplace_back(x, -1.5f + 0.05f * static_cast<float>(i), 0.0f);
            }
            set.addFibre(x < 0.0f ? leftId : rightId, points);
        }
        return set;
    };
    FibreStyle blurred;
    blurred.blurRadiusPx = 6.0f;
    FibreStyle raw = blurred;
    raw.blurRadiusPx = 0.0f;
    const auto separate = renderFibres(resources, size, view, tubes(1, 2), blurred, "separate");
    const auto merged = renderFibres(resources, size, view, tubes(1, 1), blurred, "merged");
    const auto unblurred = renderFibres(resources, size, view, tubes(1, 2), raw, "separate");

    // The step in luma between the two columns either side of the crease,
    // averaged along the tubes: a discontinuity of the normals survives as a
    // step, a blurred one becomes a slope.
    const auto jump = [](const test::LayerRender& render) {
        double sum = 0.0;
        for (int y = 54; y <= 74; ++y) {
            EXPECT_NE(render.depthAt(63, y), EMPTY_DEPTH);
            EXPECT_NE(render.depthAt(64, y), EMPTY_DEPTH);
            sum += std::abs(luma(render, 64, y) - luma(render, 63, y));
        }
        return sum / 21.0;
    };
    const double separateJump = jump(separate);
    const double mergedJump = jump(merged);
    const double rawJump = jump(unblurred);
    RecordProperty("separateJump", std::to_string(separateJump));
    RecordProperty("mergedJump", std::to_string(mergedJump));
    RecordProperty("rawJump", std::to_string(rawJump));
    EXPECT_GT(rawJump, 0.02) << "the crease is visible without blur";
    EXPECT_GT(separateJump, 0.7 * rawJump) << "separate fibres keep the seam";
    EXPECT_LT(mergedJump, 0.25 * separateJump) << "one fibre's spheres melt across it";
}

// A U-shaped fibre whose return arm runs 1 µm behind the front arm, offset so
// that the arms overlap on screen: the blur must not melt the front arm into
// the back one, so the front arm looks exactly as when the arms are two
// fibres (whose ids alone would keep them apart).
TEST_F(MetaballRendererGLTest, FibreLoopingBehindItselfDoesNotMelt) {
    ResourceManager resources(projectShaders());
    const Extent size{160, 120};
    const Camera camera{{0.0f, 0.0f, 10.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 20.0f};
    const FrameView view = viewOf(camera, size);
    std::vector<glm::vec3> front;
    std::vector<glm::vec3> back;
    for (int i = 0; i <= 64; ++i) { // x from -2 to 1.2
        front.emplace_back(-2.0f + 0.05f * static_cast<float>(i), 0.0f, 0.5f);
    }
    for (int i = 1; i < 32; ++i) { // the bend, half a turn of radius 0.5 about (1.2, y, 0)
        const float a = glm::pi<float>() * static_cast<float>(i) / 32.0f;
        const float t = static_cast<float>(i) / 32.0f;
        (i < 16 ? front : back)
            .emplace_back(1.2f + 0.5f * std::sin(a), 0.2f * t, 0.5f * std::cos(a));
    }
    for (int i = 64; i >= 0; --i) {
        back.emplace_back(-2.0f + 0.05f * static_cast<float>(i), 0.2f, -0.5f);
    }
    FibreSet looped;
    std::vector<glm::vec3> all = front;
    all.insert(all.end(), back.begin(), back.end());
    looped.addFibre(3, all);
    FibreSet split;
    split.addFibre(3, front);
    split.addFibre(8, back);

    FibreStyle style;
    style.blurRadiusPx = 8.0f;
    const auto one = renderFibres(resources, size, view, looped, style, "looped");
    const auto two = renderFibres(resources, size, view, split, style, "split");

    // The front arm left of x = 0.5 µm (away from the bend), pixels whose
    // front is the front arm (depth below 10 µm).
    const int lastColumn =
        80 + static_cast<int>(0.5f / (10.0f * std::tan(glm::radians(10.0f))) * 60.0f);
    int compared = 0;
    int edgePixels = 0;
    int maxDelta = 0;
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < lastColumn; ++x) {
            if (one.depthAt(x, y) >= 10.0f) {
                continue;
            }
            ASSERT_LT(two.depthAt(x, y), 10.0f) << "the same geometry";
            ++compared;
            // Pixels of the front arm next to the back arm.
            const bool nearBack =
                (y + 2 < size.height && one.depthAt(x, y + 2) > 10.0f &&
                 one.depthAt(x, y + 2) < 11.0f) ||
                (y >= 2 && one.depthAt(x, y - 2) > 10.0f && one.depthAt(x, y - 2) < 11.0f);
            edgePixels += nearBack ? 1 : 0;
            for (int c = 0; c < 3; ++c) {
                maxDelta = std::max(maxDelta, std::abs(one.image.view().pixel(x, y)[c] -
                                                       two.image.view().pixel(x, y)[c]));
            }
        }
    }
    EXPECT_GT(compared, 500);
    EXPECT_GT(edgePixels, 50) << "the arms overlap on screen";
    EXPECT_LE(maxDelta, 1);
}

// Two parallel tubes with a 3-pixel gap between them on screen, well inside
// the blur's reach: when the right tube is another fibre, or the same fibre
// 1 µm farther away (scaled so it projects to the same pixels), the left
// tube's pixels, those by the gap included, are exactly those of the left
// tube drawn alone; so they are, away from the bend, when the right tube is
// the return arm of a U-turn of the same fibre at the same depth (far along
// the fibre). The control, a second polyline of the same id at the same
// depth (equal arc lengths), does change them, so the gap is within reach
// and the comparison can fail.
TEST_F(MetaballRendererGLTest, BlurDoesNotCrossAGapToAnotherFibreOrDepth) {
    ResourceManager resources(projectShaders());
    const Extent size{128, 128};
    const float eyeDepth = 8.0f;
    const Camera camera{{0.0f, 0.0f, eyeDepth}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 20.0f};
    const FrameView view = viewOf(camera, size);
    const float pixelUm = 2.0f * eyeDepth * std::tan(glm::radians(10.0f)) / 128.0f;
    const float radius = 0.1f;
    const float centreX = radius + 1.5f * pixelUm; // a 3-pixel gap around x = 0
    // A tube along y at screen position x (µm at the eye depth 8) and world
    // depth z, scaled by perspective so that it covers the same pixels.
    const auto addTube = [&](FibreSet& set, std::uint32_t id, float x, float z) {
        const float scale = (eyeDepth - z) / eyeDepth;
        std::vector<glm::vec3> points;
        std::vector<float> radii;
        for (int i = 0; i <= 48; ++i) {
            points.emplace_back(x * scale, (-1.2f + 0.05f * static_cast<float>(i)) * scale, z);
            radii.push_back(radius * scale);
        }
        set.addFibre(id, points, radii);
    };
    FibreSet alone;
    addTube(alone, 1, -centreX, 0.0f);
    FibreSet otherFibre = alone;
    addTube(otherFibre, 2, centreX, 0.0f);
    FibreSet fartherPart = alone;
    addTube(fartherPart, 1, centreX, -1.0f);
    FibreSet samePart = alone;
    addTube(samePart, 1, centreX, 0.0f);
    FibreSet uTurn;
    {
        std::vector<glm::vec3> points;
        for (int i = 0; i <= 48; ++i) { // up the left arm
            points.emplace_back(-centreX, -1.2f + 0.05f * static_cast<float>(i), 0.0f);
        }
        for (int i = 1; i < 8; ++i) { // over the top, a half circle
            const float a = glm::pi<float>() * (1.0f - static_cast<float>(i) / 8.0f);
            points.emplace_back(centreX * std::cos(a), 1.2f + centreX * std::sin(a), 0.0f);
        }
        for (int i = 48; i >= 0; --i) { // down the right arm
            points.emplace_back(centreX, -1.2f + 0.05f * static_cast<float>(i), 0.0f);
        }
        const std::vector<float> radii(points.size(), radius);
        uTurn.addFibre(1, points, radii);
    }

    FibreStyle style;
    style.blurRadiusPx = 8.0f;
    const auto reference = renderFibres(resources, size, view, alone, style, "alone");
    // The largest channel difference from the reference over the left
    // tube's pixels, and the number of those pixels next to the gap.
    const auto leftDelta = [&](const test::LayerRender& render, int& gapPixels, int firstRow = 0) {
        int delta = 0;
        gapPixels = 0;
        for (int y = firstRow; y < size.height; ++y) {
            for (int x = 0; x < size.width / 2; ++x) {
                if (reference.depthAt(x, y) == EMPTY_DEPTH) {
                    EXPECT_TRUE(x < size.width / 2 - 2 || render.depthAt(x, y) == EMPTY_DEPTH)
                        << "the gap at " << x << "," << y << " stays empty";
                    continue;
                }
                EXPECT_EQ(render.depthAt(x, y), reference.depthAt(x, y)) << x << "," << y;
                gapPixels += reference.depthAt(x + 1, y) == EMPTY_DEPTH ? 1 : 0;
                for (int c = 0; c < 3; ++c) {
                    delta = std::max(delta, std::abs(render.image.view().pixel(x, y)[c] -
                                                     reference.image.view().pixel(x, y)[c]));
                }
            }
        }
        return delta;
    };
    int gapPixels = 0;
    EXPECT_EQ(leftDelta(renderFibres(resources, size, view, otherFibre, style, "other"), gapPixels),
              0)
        << "another fibre across the gap";
    EXPECT_GT(gapPixels, 60);
    EXPECT_EQ(
        leftDelta(renderFibres(resources, size, view, fartherPart, style, "farther"), gapPixels), 0)
        << "the same fibre 1 µm farther across the gap";
    // Rows below world y = 0.5 µm: 0.7 µm of blur-free arc from the bend.
    const int belowBend =
        static_cast<int>((1.0f - 0.5f / (eyeDepth * std::tan(glm::radians(10.0f)))) * 64.0f) + 1;
    EXPECT_LE(leftDelta(renderFibres(resources, size, view, uTurn, style, "u-turn"), gapPixels,
                        belowBend),
              1)
        << "the return arm of a U-turn across the gap";
    EXPECT_GT(gapPixels, 40);
    const int control =
        leftDelta(renderFibres(resources, size, view, samePart, style, "same"), gapPixels);
    RecordProperty("controlDelta", std::to_string(control));
    EXPECT_GT(control, 8) << "the same fibre at the same depth does melt across the gap";
}

TEST_F(MetaballRendererGLTest, ZeroBlurRadiusRunsNoBlurPass) {
    ResourceManager resources(projectShaders());
    const Extent size{32, 32};
    const Camera camera{{0.0f, 0.0f, 4.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 30.0f};
    const FrameView view = viewOf(camera, size);
    const FibreSet set = oneSphere({0.0f, 0.0f, 0.0f});
    FibreStyle style;
    style.blurRadiusPx = 0.0f;
    const auto raw = renderFibres(resources, size, view, set, style, "one");
    style.blurRadiusPx = 3.0f;
    const auto blurred = renderFibres(resources, size, view, set, style, "one");

    const auto names = [](const test::LayerRender& render) {
        std::vector<std::string> out;
        for (const auto& pass : render.passes) {
            out.push_back(pass.info.name);
            if (pass.info.name.starts_with("fibres.")) {
                EXPECT_EQ(pass.info.layer, "fibres");
                EXPECT_EQ(pass.info.effect, "");
                // llvmpipe cannot time the first pass of a context (-1).
                EXPECT_TRUE(pass.gpuMs >= 0.0 || pass.gpuMs == -1.0) << pass.info.name;
            }
        }
        return out;
    };
    EXPECT_EQ(names(raw), (std::vector<std::string>{"fibres.impostors", "fibres.shading", "present",
                                                    "test.read-depth"}));
    EXPECT_EQ(names(blurred), (std::vector<std::string>{
                                  "fibres.impostors", "fibres.blur.horizontal",
                                  "fibres.blur.vertical+shading", "present", "test.read-depth"}));
}

// The samples that pass the depth test while `draw` runs (every fragment of
// a pass without one).
std::uint64_t samplesPassed(const std::function<void()>& draw) {
    GLuint query = 0;
    glCreateQueries(GL_SAMPLES_PASSED, 1, &query);
    glBeginQuery(GL_SAMPLES_PASSED, query);
    draw();
    glEndQuery(GL_SAMPLES_PASSED);
    GLuint64 count = 0;
    glGetQueryObjectui64v(query, GL_QUERY_RESULT, &count);
    glDeleteQueries(1, &query);
    return count;
}

// A curved fibre sampled far more densely than its spheres need: with a
// level-of-detail tolerance of a quarter pixel most spheres are left out,
// yet the outline moves by at most a pixel and the surface depth by no more
// than the grooves the sparser spheres leave (s^2 / 8r).
TEST_F(MetaballRendererGLTest, LevelOfDetailLeavesOutSpheresButNotTheOutline) {
    ResourceManager resources(projectShaders());
    const Extent size{128, 128};
    const Camera camera{{0.0f, 0.0f, 6.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 20.0f};
    const FrameView view = viewOf(camera, size);
    FibreSet set;
    std::vector<glm::vec3> points;
    constexpr int SAMPLES = 1200; // 0.0026 µm apart on an arc of 3.1 µm
    for (int i = 0; i <= SAMPLES; ++i) {
        const float a = glm::pi<float>() * (0.1f + 0.8f * static_cast<float>(i) / SAMPLES);
        points.emplace_back(1.25f * std::cos(a), 1.25f * std::sin(a) - 0.6f,
                            0.3f * std::sin(3.0f * a));
    }
    set.addFibre(3, points);
    FibreStyle every;
    every.sphereRadiusUm = 0.1f;
    every.blurRadiusPx = 0.0f;
    FibreStyle sparse = every;
    sparse.lodTolerancePx = 0.25f;

    test::LayerRender all;
    test::LayerRender lod;
    FibreStyle none = every;
    none.sphereRadiusUm = 0.0f; // the same passes, no impostor fragments
    const std::uint64_t base =
        samplesPassed([&] { (void)renderFibres(resources, size, view, set, none, "arc"); });
    const std::uint64_t allSamples =
        samplesPassed([&] { all = renderFibres(resources, size, view, set, every, "arc"); }) - base;
    const std::uint64_t lodSamples =
        samplesPassed([&] { lod = renderFibres(resources, size, view, set, sparse, "arc"); }) -
        base;

    // About 60 px per µm here: r = 6 px allows sqrt(8 x 6 x 0.25) = 3.5 px
    // = 0.057 µm, so every 16th vertex (0.042 µm apart) is drawn. A run's
    // quad passes the depth test where one of its spheres is the nearest
    // yet: at full detail the 150 runs of 8 spheres 0.0026 µm apart overlap
    // each other nearly whole, with the level of detail ~10 runs of 8
    // spheres 0.042 µm apart hardly do (8112 -> 2045 samples when written).
    RecordProperty("impostorSamples",
                   std::to_string(allSamples) + " -> " + std::to_string(lodSamples));
    EXPECT_LT(lodSamples, allSamples / 3) << "most impostors are left out";

    const auto covered = [](const test::LayerRender& render, int x, int y) {
        return render.depthAt(x, y) != EMPTY_DEPTH;
    };
    int coveredPixels = 0;
    int outlineMoved = 0;
    double deepestGroove = 0.0;
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            coveredPixels += covered(all, x, y) ? 1 : 0;
            if (covered(all, x, y) != covered(lod, x, y)) {
                ++outlineMoved;
                // Within a pixel of the full outline: a neighbour differs.
                bool nearOutline = false;
                for (int dy = -1; dy <= 1; ++dy) {
                    for (int dx = -1; dx <= 1; ++dx) {
                        const int nx = std::clamp(x + dx, 0, size.width - 1);
                        const int ny = std::clamp(y + dy, 0, size.height - 1);
                        nearOutline = nearOutline || covered(all, nx, ny) != covered(all, x, y);
                    }
                }
                EXPECT_TRUE(nearOutline) << x << "," << y << " is over a pixel from the outline";
            } else if (covered(all, x, y)) {
                // Away from the outline, where the surface faces the eye.
                bool inner = true;
                for (int dy = -3; dy <= 3; ++dy) {
                    for (int dx = -3; dx <= 3; ++dx) {
                        const int nx = std::clamp(x + dx, 0, size.width - 1);
                        const int ny = std::clamp(y + dy, 0, size.height - 1);
                        inner = inner && covered(all, nx, ny);
                    }
                }
                if (inner) {
                    deepestGroove = std::max(
                        deepestGroove, static_cast<double>(lod.depthAt(x, y) - all.depthAt(x, y)));
                }
            }
        }
    }
    RecordProperty("outlineMoved", outlineMoved);
    ASSERT_GT(coveredPixels, 1000);
    EXPECT_LT(outlineMoved, coveredPixels / 20);
    // Leaving spheres out only takes surface away: never nearer than the
    // full union; where the surface faces the eye the grooves are about
    // 0.042^2 / 0.8 = 0.002 µm deep, here below a tenth of the radius.
    RecordProperty("deepestGroove", std::to_string(deepestGroove));
    EXPECT_LT(deepestGroove, 0.01);
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            if (covered(all, x, y) && covered(lod, x, y)) {
                EXPECT_GE(lod.depthAt(x, y), all.depthAt(x, y) - 1.0e-4f) << x << "," << y;
            }
        }
    }
}

TEST_F(MetaballRendererGLTest, OpacityScalesAlpha) {
    ResourceManager resources(projectShaders());
    const Extent size{64, 64};
    const Camera camera{{0.0f, 0.0f, 4.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 30.0f};
    const FrameView view = viewOf(camera, size);
    const FibreSet set = oneSphere({0.0f, 0.0f, 0.0f});
    FibreStyle style;
    style.sphereRadiusUm = 0.6f;
    const auto opaque = renderFibres(resources, size, view, set, style, "one");
    style.opacity = 0.4f;
    const auto translucent = renderFibres(resources, size, view, set, style, "one");
    int checked = 0;
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            // Over black, the presented linear colour is the premultiplied one.
            const std::uint8_t* a = opaque.image.view().pixel(x, y);
            const std::uint8_t* b = translucent.image.view().pixel(x, y);
            if (opaque.depthAt(x, y) == EMPTY_DEPTH) {
                EXPECT_EQ(b[0] + b[1] + b[2], 0);
                continue;
            }
            EXPECT_FLOAT_EQ(translucent.depthAt(x, y), opaque.depthAt(x, y));
            if (a[1] > 120) { // bright enough that 8-bit steps are small
                EXPECT_NEAR(srgbToLinear(b[1]) / srgbToLinear(a[1]), 0.4, 0.02);
                ++checked;
            }
        }
    }
    EXPECT_GT(checked, 100);
}

TEST_F(MetaballRendererGLTest, ZeroRadiusOrNoFibresGiveBackgroundOnly) {
    ResourceManager resources(projectShaders());
    const Extent size{48, 40};
    const Camera camera{{0.0f, 0.0f, 4.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 30.0f};
    const FrameView view = viewOf(camera, size);
    FibreStyle zeroStyle;
    zeroStyle.sphereRadiusUm = 0.0f;
    FibreSet zeroRadii;
    const std::vector<glm::vec3> points{{0.0f, 0.0f, 0.0f}, {0.1f, 0.0f, 0.0f}};
    const std::vector<float> radii{0.0f, 0.0f};
    zeroRadii.addFibre(1, points, radii);
    FibreStyle nanStyle;
    nanStyle.sphereRadiusUm = std::numeric_limits<float>::quiet_NaN();
    nanStyle.blurRadiusPx = std::numeric_limits<float>::quiet_NaN();
    nanStyle.opacity = std::numeric_limits<float>::quiet_NaN();

    const test::LayerRender renders[] = {
        renderFibres(resources, size, view, oneSphere({0.0f, 0.0f, 0.0f}), zeroStyle, "one"),
        renderFibres(resources, size, view, zeroRadii, FibreStyle{}, "zero-radii"),
        renderFibres(resources, size, view, FibreSet{}, FibreStyle{}, "empty"),
        renderFibres(resources, size, view, oneSphere({0.0f, 0.0f, 0.0f}), nanStyle, "one"),
    };
    for (const auto& render : renders) {
        for (int y = 0; y < size.height; ++y) {
            for (int x = 0; x < size.width; ++x) {
                ASSERT_EQ(render.depthAt(x, y), EMPTY_DEPTH) << x << "," << y;
                const std::uint8_t* p = render.image.view().pixel(x, y);
                ASSERT_EQ(p[0] + p[1] + p[2], 0) << x << "," << y;
            }
        }
    }
}

// Segments far below a pixel, down to denormal floats (the level of detail
// divides by the longest one): the fibre is one sphere, at its coarsest.
TEST_F(MetaballRendererGLTest, VanishingSegmentsGiveOneSphere) {
    ResourceManager resources(projectShaders());
    const Extent size{64, 48};
    const Camera camera{{0.0f, 0.0f, 6.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 30.0f};
    const FrameView view = viewOf(camera, size);
    FibreStyle style;
    style.sphereRadiusUm = 0.5f;
    style.lodTolerancePx = 4.0f;
    for (const float step : {1.0e-30f, 1.0e-44f}) {
        FibreSet set;
        std::vector<glm::vec3> points;
        for (int i = 0; i < 100; ++i) {
            points.emplace_back(step * static_cast<float>(i), 0.0f, 0.0f);
        }
        set.addFibre(1, points);
        const auto render =
            renderFibres(resources, size, view, set, style, "vanishing-" + std::to_string(step));
        EXPECT_GT(expectMatchesRayCast(render, {{{0.0f, 0.0f, 0.0f}, 0.5f}}, view, size), 100)
            << "segments of " << step << " µm";
    }
}

TEST_F(MetaballRendererGLTest, ExtremeAspectsAndDepthRangesGiveFiniteDepths) {
    ResourceManager resources(projectShaders());
    const Camera camera{{0.3f, 0.2f, 10.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 30.0f};
    const std::vector<Sphere> spheres{{{0.0f, 0.0f, 0.0f}, 2.0f}, {{1.5f, 0.2f, 1.0f}, 1.2f}};
    FibreSet set;
    const std::vector<glm::vec3> points{spheres[0].centre, spheres[1].centre};
    const std::vector<float> radii{spheres[0].radius, spheres[1].radius};
    set.addFibre(1, points, radii);
    FibreStyle style;
    style.blurRadiusPx = 4.0f;
    for (const Extent size : {Extent{1, 4096}, Extent{4096, 1}}) {
        const FrameView view = viewOf(camera, size);
        const auto render = renderFibres(resources, size, view, set, style, "pair");
        EXPECT_GT(expectMatchesRayCast(render, spheres, view, size), 0)
            << size.width << "x" << size.height;
    }
    const Extent size{96, 64};
    const FrameView view = viewOf(camera, size, {1.0e-4f, 1.0e6f});
    const auto render = renderFibres(resources, size, view, set, style, "pair");
    EXPECT_GT(expectMatchesRayCast(render, spheres, view, size), 500);
}

TEST_F(MetaballRendererGLTest, EyeInsideASphereClipsItAndShowsTheOthers) {
    ResourceManager resources(projectShaders());
    const Extent size{64, 48};
    const Camera camera{{0.0f, 0.0f, 0.3f}, {0.0f, 0.0f, -1.0f}, {0.0f, 1.0f, 0.0f}, 60.0f};
    const FrameView view = viewOf(camera, size, {1.0e-3f, 100.0f});
    FibreSet set;
    const std::vector<glm::vec3> points{{0.0f, 0.0f, 0.0f}, {0.5f, 0.0f, -3.0f}};
    const std::vector<float> radii{1.0f, 0.5f};
    set.addFibre(1, points, radii);
    const auto render = renderFibres(resources, size, view, set, FibreStyle{}, "inside");
    // The sphere around the eye is clipped by the near plane like a surface:
    // only the far one shows.
    EXPECT_GT(expectMatchesRayCast(render, {{{0.5f, 0.0f, -3.0f}, 0.5f}}, view, size), 20);
}

TEST_F(MetaballRendererGLTest, SameInputTwiceGivesIdenticalBytes) {
    ResourceManager resources(projectShaders());
    const Extent size{96, 72};
    const Camera camera{{1.0f, 2.0f, 6.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 35.0f};
    const FrameView view = viewOf(camera, size);
    FibreSet set;
    for (std::uint32_t f = 0; f < 5; ++f) {
        std::vector<glm::vec3> points;
        for (int i = 0; i < 40; ++i) {
            const float t = static_cast<float>(i) * 0.06f;
            points.emplace_back(-1.2f + t, std::sin(t * 2.0f + static_cast<float>(f)) * 0.5f,
                                0.3f * static_cast<float>(f) - 0.6f);
        }
        set.addFibre(f, points);
    }
    const auto first = renderFibres(resources, size, view, set, FibreStyle{}, "five");
    const auto second = renderFibres(resources, size, view, set, FibreStyle{}, "five");
    EXPECT_TRUE(std::equal(first.image.bytes().begin(), first.image.bytes().end(),
                           second.image.bytes().begin(), second.image.bytes().end()));
    EXPECT_EQ(first.depth, second.depth);
}

TEST_F(MetaballRendererGLTest, GpuCopyIsMadeOncePerKey) {
    ResourceManager resources(projectShaders());
    const Extent size{16, 16};
    const Camera camera{{0.0f, 0.0f, 4.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 30.0f};
    const FrameView view = viewOf(camera, size);
    const FibreSet set = oneSphere({0.0f, 0.0f, 0.0f});
    (void)renderFibres(resources, size, view, set, FibreStyle{}, "v1");
    const std::size_t datasets = resources.counts().datasets;
    (void)renderFibres(resources, size, view, set, FibreStyle{}, "v1");
    EXPECT_EQ(resources.counts().datasets, datasets);
    EXPECT_EQ(resources.dataset<GpuFibres>("fibres/v1").vertexCount(), 1u);
    (void)renderFibres(resources, size, view, set, FibreStyle{}, "v2");
    EXPECT_EQ(resources.counts().datasets, datasets + 1);
}

template <class T>
std::vector<T> readBuffer(const gl::Buffer& buffer, std::size_t first, std::size_t count) {
    std::vector<T> out(count);
    glGetNamedBufferSubData(buffer.id(), static_cast<GLintptr>(first * sizeof(T)),
                            static_cast<GLsizeiptr>(count * sizeof(T)), out.data());
    return out;
}

TEST_F(GpuFibresGLTest, UploadsEveryPageInOrderWithRadiiArcLengthsAndRuns) {
    // Enough points to span two 4 MiB pages of centres (2^18 vec3 each).
    FibreSet set;
    const std::size_t perPage = set.points().elementsPerBlock();
    std::vector<glm::vec3> points;
    std::vector<float> radii;
    const std::size_t total = perPage + 1000;
    for (std::size_t i = 0; i < total; ++i) {
        const auto f = static_cast<float>(i);
        points.emplace_back(f, -f, 0.5f * f);
        radii.push_back(0.001f * static_cast<float>(i % 997));
    }
    const std::size_t split = perPage - 10;
    set.addFibre(7, std::span(points).first(split), std::span(radii).first(split));
    set.addFibre(UINT32_MAX, std::span(points).subspan(split), std::span(radii).subspan(split));
    ASSERT_GT(set.points().blockCount(), 1u);

    const GpuFibres gpu(set);
    EXPECT_EQ(gpu.vertexCount(), total);
    EXPECT_TRUE(gpu.hasRadii());
    const std::size_t from = perPage - 20;
    const auto spheres = readBuffer<glm::vec4>(gpu.spheres(), from, 40);
    const auto arcs = readBuffer<float>(gpu.arcLengths(), from, 40);
    for (std::size_t i = 0; i < 40; ++i) {
        EXPECT_EQ(glm::vec3(spheres[i]), points[from + i]) << from + i;
        EXPECT_EQ(spheres[i].w, radii[from + i]) << from + i;
        // Consecutive points are (1, -1, 0.5) apart, 1.5 µm; each polyline
        // starts again at 0.
        const std::size_t along = from + i < split ? from + i : from + i - split;
        EXPECT_FLOAT_EQ(arcs[i], static_cast<float>(1.5 * static_cast<double>(along))) << from + i;
    }
    EXPECT_EQ(glm::vec3(readBuffer<glm::vec4>(gpu.spheres(), total - 1, 1)[0]), points.back());

    // The runs as built on the CPU (SphereRunsTest.cpp), byte for byte.
    const std::vector<SphereRun> expected = buildSphereRuns(set);
    ASSERT_EQ(gpu.runCount(), expected.size());
    const auto runs = readBuffer<SphereRun>(gpu.runs(), 0, expected.size());
    EXPECT_EQ(std::memcmp(runs.data(), expected.data(), expected.size() * sizeof(SphereRun)), 0);
}

TEST_F(GpuFibresGLTest, EmptySetAndSetWithoutRadiiMakeOnlyWhatTheyNeed) {
    const GpuFibres empty{FibreSet{}};
    EXPECT_EQ(empty.vertexCount(), 0u);
    EXPECT_EQ(empty.runCount(), 0u);
    EXPECT_FALSE(empty.spheres());
    EXPECT_FALSE(empty.runs());
    empty.drawImpostors(0); // draws nothing, needs nothing bound
    const GpuFibres plain(oneSphere({1.0f, 2.0f, 3.0f}));
    EXPECT_FALSE(plain.hasRadii());
    EXPECT_EQ(plain.runCount(), 1u);
    EXPECT_EQ(readBuffer<glm::vec4>(plain.spheres(), 0, 1)[0], glm::vec4(1.0f, 2.0f, 3.0f, 0.0f))
        << "radius 0: the style's applies";
}

} // namespace
} // namespace marion
