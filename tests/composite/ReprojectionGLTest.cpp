// Image-space reprojection (composite/Reprojection.h) on synthetic scenes of
// known depth, ray-traced on the CPU: a frame warped by a small orbit
// matches the frame ray-traced from the new camera; the same camera gives
// the frame back; depth codes keep their precision and turn every
// non-depth into "empty"; and the hard cases (an empty view, a camera inside
// the geometry, a dolly through the near plane, non-finite depths) stay
// finite and say how much they invented.
#include "GlTest.h"

#include <marion/composite/Reprojection.h>
#include <marion/core/Error.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/LayerPasses.h>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

namespace marion {
namespace {

// Every warp test runs for both ways of moving pixels (WarpMethod).
class ReprojectionGLTest : public test::GLTest, public ::testing::WithParamInterface<WarpMethod> {
protected:
    [[nodiscard]] static ReprojectionOptions options() {
        ReprojectionOptions o;
        o.method = GetParam();
        return o;
    }
};

constexpr Extent FRAME{320, 180};
const glm::vec3 BACKGROUND_SRGB{0.1f, 0.12f, 0.15f};

// An axis-aligned rectangle facing +z (or -z), a smooth pattern on it.
struct Panel {
    float z;
    glm::vec2 min;
    glm::vec2 max;
    float blue; // tells the panels apart
};

// A scene of panels, ray-traced: colour (sRGB) and linear depth per pixel.
struct Scene {
    std::vector<Panel> panels;

    struct Hit {
        glm::vec3 colour;
        float depth = EMPTY_DEPTH;
    };

    [[nodiscard]] Hit trace(const Camera& camera, Extent size, int px, int py) const {
        const glm::vec3 forward = glm::normalize(camera.target - camera.eye);
        const glm::vec3 right = glm::normalize(glm::cross(forward, camera.up));
        const glm::vec3 up = glm::cross(right, forward);
        const float t = std::tan(glm::radians(camera.fovDeg) * 0.5f);
        const float aspect = static_cast<float>(size.width) / static_cast<float>(size.height);
        const float nx = ((static_cast<float>(px) + 0.5f) / static_cast<float>(size.width)) * 2 - 1;
        const float ny =
            ((static_cast<float>(py) + 0.5f) / static_cast<float>(size.height)) * 2 - 1;
        const glm::vec3 ray = forward + right * (nx * t * aspect) + up * (ny * t);
        Hit best{BACKGROUND_SRGB, EMPTY_DEPTH};
        float nearest = std::numeric_limits<float>::infinity();
        for (const Panel& panel : panels) {
            if (std::abs(ray.z) < 1e-9f) {
                continue;
            }
            const float s = (panel.z - camera.eye.z) / ray.z;
            if (!(s > 0.0f) || s >= nearest) {
                continue;
            }
            const glm::vec3 p = camera.eye + ray * s;
            if (p.x < panel.min.x || p.x > panel.max.x || p.y < panel.min.y || p.y > panel.max.y) {
                continue;
            }
            nearest = s;
            // Smooth, so that resampling alone costs little PSNR.
            best.colour = {0.5f + 0.35f * std::sin(p.x / 3.0f), 0.5f + 0.35f * std::cos(p.y / 2.5f),
                           panel.blue};
            best.depth = s; // the ray's forward component is 1: depth along the axis
        }
        return best;
    }

    // The frame of `camera`: RGBA8 top-down, and linear depth bottom-up.
    struct Frame {
        Image colour;
        std::vector<float> depth;
    };
    [[nodiscard]] Frame render(const Camera& camera, Extent size) const {
        Frame frame{Image(size.width, size.height, PixelFormat::RGBA8),
                    std::vector<float>(static_cast<std::size_t>(size.width) *
                                       static_cast<std::size_t>(size.height))};
        for (int y = 0; y < size.height; ++y) {
            for (int x = 0; x < size.width; ++x) {
                const Hit hit = trace(camera, size, x, y); // y from the bottom
                std::uint8_t* p = frame.colour.pixel(x, size.height - 1 - y);
                for (int c = 0; c < 3; ++c) {
                    p[c] = static_cast<std::uint8_t>(
                        std::lround(std::clamp(hit.colour[c], 0.0f, 1.0f) * 255.0f));
                }
                p[3] = 255;
                frame.depth[static_cast<std::size_t>(y) * static_cast<std::size_t>(size.width) +
                            static_cast<std::size_t>(x)] = hit.depth;
            }
        }
        return frame;
    }
};

// A wall of panels at z = 0 with a smaller one 20 µm in front of it.
Scene stage() {
    return {{{0.0f, {-40.0f, -25.0f}, {40.0f, 25.0f}, 0.2f},
             {20.0f, {-10.0f, -6.0f}, {10.0f, 6.0f}, 0.9f}}};
}

Camera front(float distance = 100.0f) {
    Camera camera;
    camera.eye = {0.0f, 0.0f, distance};
    camera.target = {0.0f, 0.0f, 0.0f};
    camera.up = {0.0f, 1.0f, 0.0f};
    camera.fovDeg = 40.0f;
    return camera;
}

// `camera` orbited by `degrees` about the y axis through its target.
Camera orbit(Camera camera, float degrees) {
    const float a = glm::radians(degrees);
    const glm::vec3 offset = camera.eye - camera.target;
    camera.eye =
        camera.target + glm::vec3(std::cos(a) * offset.x + std::sin(a) * offset.z, offset.y,
                                  -std::sin(a) * offset.x + std::cos(a) * offset.z);
    return camera;
}

std::vector<std::uint16_t> codesOf(const std::vector<float>& depth, const Camera& camera) {
    std::vector<std::uint16_t> codes(depth.size());
    const float distance = DepthCode::distanceOf(camera);
    for (std::size_t i = 0; i < depth.size(); ++i) {
        codes[i] = DepthCode::encode(depth[i], distance);
    }
    return codes;
}

struct Warp {
    Image image;
    double holes = 0.0;
    double invented = 0.0;
};

Warp reproject(FrameReprojector& reprojector, const Scene::Frame& source, const Camera& from,
               const Camera& to, const ReprojectionOptions& options, Extent size = FRAME) {
    const std::vector<std::uint16_t> codes = codesOf(source.depth, from);
    const Reprojected warped = reprojector.reproject(
        {source.colour.view(), codes, {source.colour.width(), source.colour.height()}, from}, to,
        size, options);
    return {readColour(*warped.target), warped.holeFraction, warped.inventedFraction};
}

bool everyPixelIs(const Image& image, const std::uint8_t* sample, int tolerance) {
    for (int y = 0; y < image.height(); ++y) {
        for (int x = 0; x < image.width(); ++x) {
            const std::uint8_t* p = image.view().pixel(x, y);
            for (int c = 0; c < 3; ++c) {
                if (std::abs(int(p[c]) - int(sample[c])) > tolerance) {
                    return false;
                }
            }
        }
    }
    return true;
}

TEST(DepthCodeTest, CodesKeepTwoTenThousandthsOfRelativeDepthAcrossTheRange) {
    const float distance = 50.0f;
    double worst = 0.0;
    for (float depth = distance * 1.01e-3f; depth < distance * 0.99e3f; depth *= 1.013f) {
        const std::uint16_t code = DepthCode::encode(depth, distance);
        ASSERT_NE(code, DepthCode::EMPTY);
        worst = std::max(worst,
                         std::abs(double(DepthCode::decode(code, distance)) / double(depth) - 1.0));
    }
    EXPECT_LT(worst, 1.1e-4); // half a step of exp(ln(1e6) / 65534)
    // Out of range: clamped, not empty.
    EXPECT_EQ(DepthCode::encode(distance * 1e-6f, distance), 1);
    EXPECT_EQ(DepthCode::encode(distance * 1e6f, distance), 65535);
}

TEST(DepthCodeTest, WhatIsNotAPositiveFiniteDepthIsEmpty) {
    for (const float depth : {0.0f, -1.0f, EMPTY_DEPTH, std::numeric_limits<float>::infinity(),
                              std::numeric_limits<float>::quiet_NaN()}) {
        EXPECT_EQ(DepthCode::encode(depth, 10.0f), DepthCode::EMPTY) << depth;
    }
    EXPECT_EQ(DepthCode::encode(5.0f, 0.0f), DepthCode::EMPTY);
    EXPECT_EQ(DepthCode::encode(5.0f, std::numeric_limits<float>::quiet_NaN()), DepthCode::EMPTY);
    EXPECT_TRUE(std::isinf(DepthCode::decode(DepthCode::EMPTY, 10.0f)));
}

TEST(CameraOffsetTest, OrbitsPansRollsAndDolliesAreMeasuredApart) {
    const Camera from = front();
    const CameraOffset same = cameraOffset(from, from);
    EXPECT_EQ(same.degrees, 0.0);
    EXPECT_EQ(same.dolly, 0.0);
    EXPECT_TRUE(same.within(0.0, 0.0));
    EXPECT_NEAR(cameraOffset(from, orbit(from, 2.0f)).degrees, 2.0, 1e-3);
    EXPECT_NEAR(cameraOffset(from, orbit(from, 2.0f)).dolly, 0.0, 1e-6);
    const CameraOffset dollied = cameraOffset(from, front(110.0f));
    EXPECT_NEAR(dollied.degrees, 0.0, 1e-3);
    EXPECT_NEAR(dollied.dolly, std::log(1.1), 1e-5);
    Camera pan = from;
    pan.target = {100.0f * std::tan(glm::radians(3.0f)), 0.0f, 0.0f};
    EXPECT_NEAR(cameraOffset(from, pan).degrees, 3.0, 1e-2);
    Camera roll = from;
    roll.up = {std::sin(glm::radians(5.0f)), std::cos(glm::radians(5.0f)), 0.0f};
    EXPECT_NEAR(cameraOffset(from, roll).degrees, 5.0, 1e-3);
    Camera wider = from;
    wider.fovDeg = 45.0f;
    EXPECT_FALSE(cameraOffset(from, wider).within(180.0, 10.0));
    // Degenerate cameras are far, not NaN.
    Camera broken = from;
    broken.eye = broken.target;
    const CameraOffset far = cameraOffset(from, broken);
    EXPECT_FALSE(far.within(10.0, 10.0));
    EXPECT_FALSE(std::isnan(far.degrees));
}

TEST_P(ReprojectionGLTest, TheGpuEncodesDepthAsTheCpuDoes) {
    const Extent size{8, 4};
    std::vector<float> depth(32);
    for (std::size_t i = 0; i < depth.size(); ++i) {
        depth[i] = 0.37f * std::pow(1.7f, static_cast<float>(i));
    }
    depth[3] = EMPTY_DEPTH;
    depth[4] = std::numeric_limits<float>::quiet_NaN();
    depth[5] = std::numeric_limits<float>::infinity();
    depth[6] = 0.0f;
    gl::Texture linear{GL_TEXTURE_2D};
    glTextureStorage2D(linear.id(), 1, GL_R32F, size.width, size.height);
    glTextureSubImage2D(linear.id(), 0, 0, 0, size.width, size.height, GL_RED, GL_FLOAT,
                        depth.data());
    ResourceManager resources(projectShaders());
    FrameReprojector reprojector(resources);
    const Camera camera = front(40.0f);
    const std::vector<std::uint16_t> codes = reprojector.encodeDepth(linear, size, camera);
    ASSERT_EQ(codes.size(), depth.size());
    const std::vector<std::uint16_t> expected = codesOf(depth, camera);
    for (std::size_t i = 0; i < codes.size(); ++i) {
        EXPECT_NEAR(codes[i], expected[i], 1) << "pixel " << i << ", depth " << depth[i];
        EXPECT_EQ(codes[i] == DepthCode::EMPTY, expected[i] == DepthCode::EMPTY) << i;
    }
}

TEST_P(ReprojectionGLTest, TheSameCameraGivesTheFrameBack) {
    ResourceManager resources(projectShaders());
    FrameReprojector reprojector(resources);
    const Scene scene = stage();
    const Camera camera = front();
    const Scene::Frame frame = scene.render(camera, FRAME);
    const Warp warp = reproject(reprojector, frame, camera, camera, options());
    EXPECT_EQ(warp.holes, 0.0);
    EXPECT_GT(peakSignalToNoise(frame.colour.view(), warp.image.view()), 60.0);
}

TEST_P(ReprojectionGLTest, ATwoDegreeOrbitMatchesTheFrameRenderedThere) {
    ResourceManager resources(projectShaders());
    FrameReprojector reprojector(resources);
    const Scene scene = stage();
    const Camera from = front();
    const Camera to = orbit(from, 2.0f);
    const Scene::Frame source = scene.render(from, FRAME);
    const Scene::Frame exact = scene.render(to, FRAME);
    const Warp warp = reproject(reprojector, source, from, to, options());
    const double psnr = peakSignalToNoise(exact.colour.view(), warp.image.view());
    // Not warping at all is much worse: the test measures the warp. What
    // is left are the panels' aliased edges, a pixel off here and there.
    const double still = peakSignalToNoise(exact.colour.view(), source.colour.view());
    // The splat moves whole pixels (no resampling between them): less exact.
    const bool mesh = GetParam() == WarpMethod::Mesh;
    EXPECT_GT(psnr, mesh ? 32.0 : 28.5) << "still frame: " << still << " dB";
    EXPECT_GT(psnr, still + (mesh ? 4.0 : 1.0));
    // The panel in front uncovers a strip of the wall, the wall a strip of
    // the background, and a strip of the frame's edge comes into view; only
    // the first is invented from geometry.
    EXPECT_GT(warp.holes, 0.0);
    EXPECT_LT(warp.holes, 0.08);
    EXPECT_GT(warp.invented, 0.0);
    EXPECT_LT(warp.invented, 0.01);
}

TEST_P(ReprojectionGLTest, AMagnifyingDollyLeavesNoCracks) {
    ResourceManager resources(projectShaders());
    FrameReprojector reprojector(resources);
    const Scene scene{{{0.0f, {-80.0f, -50.0f}, {80.0f, 50.0f}, 0.2f}}}; // the wall fills the view
    const Camera from = front(100.0f);
    const Camera to = front(80.0f); // a fifth nearer: each source pixel spans 1.25
    const Scene::Frame source = scene.render(from, FRAME);
    const Warp warp = reproject(reprojector, source, from, to, options());
    EXPECT_EQ(warp.holes, 0.0);
    EXPECT_GT(peakSignalToNoise(scene.render(to, FRAME).colour.view(), warp.image.view()), 30.0);
}

TEST_P(ReprojectionGLTest, AnEmptyViewStaysTheBackground) {
    ResourceManager resources(projectShaders());
    FrameReprojector reprojector(resources);
    const Scene nothing;
    const Camera from = front();
    const Scene::Frame source = nothing.render(from, FRAME);
    const Warp warp = reproject(reprojector, source, from, orbit(from, 5.0f), options());
    const std::uint8_t background[3] = {source.colour.view().pixel(0, 0)[0],
                                        source.colour.view().pixel(0, 0)[1],
                                        source.colour.view().pixel(0, 0)[2]};
    // The strip that came into view is filled from the background beside it.
    EXPECT_GT(warp.holes, 0.0);
    EXPECT_EQ(warp.invented, 0.0);
    EXPECT_TRUE(everyPixelIs(warp.image, background, 0));
}

TEST_P(ReprojectionGLTest, ACameraInsideTheGeometryWarpsWhatSurroundsIt) {
    ResourceManager resources(projectShaders());
    FrameReprojector reprojector(resources);
    // The eye between two walls, looking at the far one: everything in view
    // is nearer than the camera's target distance would suggest.
    const Scene box{{{0.0f, {-200.0f, -200.0f}, {200.0f, 200.0f}, 0.3f}}};
    Camera from;
    from.eye = {0.0f, 0.0f, 12.0f};
    from.target = {0.0f, 0.0f, 11.0f}; // a target 1 µm away: codes relative to 1 µm
    from.up = {0.0f, 1.0f, 0.0f};
    Camera to = from;
    to.target = {std::sin(glm::radians(1.0f)), 0.0f, 12.0f - std::cos(glm::radians(1.0f))};
    const Scene::Frame source = box.render(from, FRAME);
    const Warp warp = reproject(reprojector, source, from, to, options());
    EXPECT_GT(peakSignalToNoise(box.render(to, FRAME).colour.view(), warp.image.view()), 30.0);
    EXPECT_LT(warp.holes, 0.03);
}

TEST_P(ReprojectionGLTest, GeometryTheDollyPassesIsDroppedNotSmeared) {
    ResourceManager resources(projectShaders());
    FrameReprojector reprojector(resources);
    const Scene scene = stage();
    const Camera from = front(100.0f);
    const Camera to = front(15.0f); // past the front panel at z = 20
    const Scene::Frame source = scene.render(from, FRAME);
    const Warp warp = reproject(reprojector, source, from, to, options());
    // No pixel of the front panel (blue 0.9) is left in the frame: it is
    // behind the eye now.
    int front = 0;
    for (int y = 0; y < FRAME.height; ++y) {
        for (int x = 0; x < FRAME.width; ++x) {
            front += warp.image.view().pixel(x, y)[2] > 200 ? 1 : 0;
        }
    }
    EXPECT_EQ(front, 0);
    // What it hid was never seen: most of the frame is a hole, far too much
    // to serve.
    EXPECT_GT(warp.holes, 0.3);
}

TEST_P(ReprojectionGLTest, NonFiniteDepthsWarpAsBackground) {
    ResourceManager resources(projectShaders());
    FrameReprojector reprojector(resources);
    const Scene scene = stage();
    const Camera from = front();
    Scene::Frame source = scene.render(from, FRAME);
    // Every depth a scene may leave at its far plane or beyond: each pixel
    // then travels as a direction, so the same camera puts it back in place.
    for (std::size_t i = 0; i < source.depth.size(); ++i) {
        source.depth[i] = i % 3 == 0   ? std::numeric_limits<float>::quiet_NaN()
                          : i % 3 == 1 ? std::numeric_limits<float>::infinity()
                                       : EMPTY_DEPTH;
    }
    const Warp same = reproject(reprojector, source, from, from, options());
    EXPECT_EQ(same.holes, 0.0);
    EXPECT_GT(peakSignalToNoise(source.colour.view(), same.image.view()), 60.0);
    // Turned by a degree, only the strip at the edge is new (and, splatted,
    // a few cracks between pixels that spread apart).
    const Warp turned = reproject(reprojector, source, from, orbit(from, 1.0f), options());
    EXPECT_GT(turned.holes, 0.0);
    EXPECT_LT(turned.holes, GetParam() == WarpMethod::Mesh ? 0.03 : 0.04);
    EXPECT_EQ(turned.invented, 0.0);
}

TEST_P(ReprojectionGLTest, AMismatchedSourceIsRefused) {
    ResourceManager resources(projectShaders());
    FrameReprojector reprojector(resources);
    const Scene::Frame source = stage().render(front(), FRAME);
    const std::vector<std::uint16_t> codes(10);
    EXPECT_THROW(
        (void)reprojector.reproject({source.colour.view(), codes, FRAME, front()}, front(), FRAME),
        ConfigError);
    Camera broken = front();
    broken.target = broken.eye;
    const std::vector<std::uint16_t> all(static_cast<std::size_t>(FRAME.width) *
                                         static_cast<std::size_t>(FRAME.height));
    EXPECT_THROW(
        (void)reprojector.reproject({source.colour.view(), all, FRAME, front()}, broken, FRAME),
        ConfigError);
}

INSTANTIATE_TEST_SUITE_P(Methods, ReprojectionGLTest,
                         ::testing::Values(WarpMethod::Mesh, WarpMethod::Splat),
                         [](const ::testing::TestParamInfo<WarpMethod>& method) {
                             return method.param == WarpMethod::Mesh ? "Mesh" : "Splat";
                         });

} // namespace
} // namespace marion
