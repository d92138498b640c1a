#include "GlTest.h"
#include "LayerTestHarness.h"
#include "PixelCompare.h"

#include <marion/data/Mesh.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/SurfaceRenderer.h>

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace marion {
namespace {

class SurfaceRendererGLTest : public test::GLTest {
protected:
    ResourceManager resources{projectShaders()};
    const Mesh sphere = makeIcosphere(4, 2.0f); // radius 2 µm at the origin
    Camera camera() const {
        Camera c;
        c.eye = {0.0f, 0.0f, 10.0f};
        c.target = glm::vec3(0.0f);
        c.up = {0.0f, 1.0f, 0.0f};
        c.fovDeg = 30.0f;
        return c;
    }
    test::LayerRender render(const SurfaceStyle& style, Extent size = {128, 128}) {
        return render(style, sphere, "ball-v1", camera(), size);
    }
    test::LayerRender render(const SurfaceStyle& style, const Mesh& mesh, const std::string& key,
                             const Camera& eye, Extent size = {128, 128}) {
        const FrameView view = makeReversedZFrameView(eye, float(size.width) / float(size.height),
                                                      glm::vec3(0.0f), 2.0f);
        return test::renderLayer(
            resources, size, view,
            [&](FrameGraph& graph, const LayerFrame& frame) {
                return SurfaceRenderer::addPasses(graph, frame, "ball", key, mesh, style);
            },
            glm::vec3(1.0f)); // white background: dark contours show
    }
};

TEST_F(SurfaceRendererGLTest, DepthIsTheDistanceToTheFrontOfTheSurface) {
    SurfaceStyle style;
    style.contourWidthPx = 0.0f;
    const auto result = render(style);
    EXPECT_NEAR(result.depthAt(64, 64), 8.0f, 0.02f) << "eye at 10, sphere front at 2";
    EXPECT_FLOAT_EQ(result.depthAt(2, 2), EMPTY_DEPTH);
    EXPECT_FALSE(result.ran("ball.contour")) << "no contour width, no contour pass";
    EXPECT_TRUE(result.ran("ball.surface"));
}

TEST_F(SurfaceRendererGLTest, SilhouetteGetsADarkContour) {
    SurfaceStyle style;
    style.colour = glm::vec3(0.9f);
    style.fresnel = 0.0f;
    style.contourWidthPx = 2.0f;
    const auto result = render(style);
    ASSERT_TRUE(result.ran("ball.contour"));
    // Walk from the centre to the right until the background: the last
    // pixels of the ball are the contour, darker than the inside.
    int edge = 64;
    while (edge < 127 && result.depthAt(edge + 1, 64) < EMPTY_DEPTH) {
        ++edge;
    }
    const auto luminance = [&](int x) {
        const std::uint8_t* p = result.image.view().pixel(x, 64);
        return (p[0] + p[1] + p[2]) / 3.0;
    };
    EXPECT_LT(luminance(edge), 90.0) << "contour at x=" << edge;
    EXPECT_GT(luminance(64), 150.0) << "the inside is not outlined";
}

TEST_F(SurfaceRendererGLTest, LinesBlendedInPlaceMatchTheCopyingContourPass) {
    // Without a halo the contour is blended onto the layer's own colour; a
    // halo too narrow to reach any pixel (0.5 px) takes the copying pass,
    // which must draw the same lines.
    SurfaceStyle style;
    style.colour = glm::vec3(0.8f, 0.6f, 0.3f);
    style.opacity = 0.7f;
    style.fresnel = 1.5f;
    style.contourWidthPx = 2.0f;
    style.contourColour = glm::vec3(0.1f, 0.0f, 0.3f);
    Camera c = camera();
    c.eye = {4.0f, 3.0f, 8.0f}; // off-axis: the sphere's rim is not symmetric
    const auto inPlace = render(style, sphere, "ball-v1", c);
    style.haloWidthPx = 0.5f;
    const auto copied = render(style, sphere, "ball-v1", c);
    ASSERT_TRUE(inPlace.ran("ball.contour"));
    int lines = 0;
    for (int y = 0; y < 128; ++y) {
        for (int x = 0; x < 128; ++x) {
            ASSERT_EQ(inPlace.depthAt(x, y), copied.depthAt(x, y)) << x << "," << y;
            const std::uint8_t* a = inPlace.image.view().pixel(x, y);
            const std::uint8_t* b = copied.image.view().pixel(x, y);
            for (int k = 0; k < 4; ++k) {
                ASSERT_NEAR(a[k], b[k], 1) << x << "," << y; // half-float blending
            }
        }
    }
    // The lines are there: without them the rim is lighter.
    style.haloWidthPx = 0.0f;
    style.contourWidthPx = 0.0f;
    const auto plain = render(style, sphere, "ball-v1", c);
    for (int y = 0; y < 128; ++y) {
        for (int x = 0; x < 128; ++x) {
            lines += test::samePixel(plain.image, inPlace.image, x, y) ? 0 : 1;
        }
    }
    EXPECT_GT(lines, 100);
}

TEST_F(SurfaceRendererGLTest, HaloRingsTheSilhouetteJustBehindIt) {
    SurfaceStyle style;
    style.colour = glm::vec3(0.9f);
    style.fresnel = 0.0f;
    style.contourWidthPx = 0.0f;
    style.haloWidthPx = 6.0f;
    style.haloColour = glm::vec3(0.0f);
    const auto result = render(style);
    style.haloWidthPx = 0.0f;
    const auto plain = render(style);
    int edge = 64; // the last pixel of the sphere on row 64
    while (edge < 127 && plain.depthAt(edge + 1, 64) < EMPTY_DEPTH) {
        ++edge;
    }
    ASSERT_LT(edge, 115); // room for the halo and beyond
    EXPECT_EQ(result.depthAt(edge, 64), plain.depthAt(edge, 64)) << "the sphere is unchanged";
    const float rim = result.depthAt(edge, 64);
    const auto luminance = [&](int x) {
        const std::uint8_t* p = result.image.view().pixel(x, 64);
        return (p[0] + p[1] + p[2]) / 3.0;
    };
    // Next to the sphere: dark halo, behind the rim; far out: the background.
    EXPECT_LT(luminance(edge + 2), 140.0);
    EXPECT_GT(result.depthAt(edge + 2, 64), rim * 0.99f) << "just behind the rim";
    EXPECT_LT(result.depthAt(edge + 2, 64), rim * 1.01f);
    EXPECT_GT(luminance(edge + 12), 250.0) << "beyond the halo's width";
    EXPECT_FLOAT_EQ(result.depthAt(edge + 12, 64), EMPTY_DEPTH);
}

TEST_F(SurfaceRendererGLTest, FresnelMakesTheMiddleClearAndTheRimDense) {
    SurfaceStyle style;
    style.colour = glm::vec3(0.0f); // black surface over the white background
    style.fresnel = 2.5f;
    style.contourWidthPx = 0.0f;
    const auto result = render(style);
    const auto luminance = [&](int x) {
        const std::uint8_t* p = result.image.view().pixel(x, 64);
        return (p[0] + p[1] + p[2]) / 3.0;
    };
    int edge = 64;
    while (edge < 127 && result.depthAt(edge + 1, 64) < EMPTY_DEPTH) {
        ++edge;
    }
    EXPECT_GT(luminance(64), 200.0) << "the middle shows what lies behind";
    EXPECT_LT(luminance(edge - 1), luminance(64) - 60.0) << "the rim is dense";
}

Mesh inverted(Mesh mesh) {
    for (std::size_t f = 0; f < mesh.triangleCount(); ++f) {
        std::swap(mesh.indices[3 * f + 1], mesh.indices[3 * f + 2]);
    }
    return mesh;
}

TEST_F(SurfaceRendererGLTest, CullingHiddenFacesChangesNoPixel) {
    // The same sphere wound outward (back faces culled) and with one
    // triangle twice (its winding Unknown: nothing culled) gives the same
    // pixels and depths; wound inward (front faces culled), the same up to
    // rounding.
    Mesh doubled = sphere;
    doubled.indices.append(
        std::vector<std::uint32_t>{sphere.indices[0], sphere.indices[1], sphere.indices[2]});
    const Mesh inward = inverted(sphere);
    ASSERT_EQ(closedWinding(sphere), MeshWinding::Outward);
    ASSERT_EQ(closedWinding(inward), MeshWinding::Inward);
    ASSERT_EQ(closedWinding(doubled), MeshWinding::Unknown);
    SurfaceStyle style;
    style.fresnel = 2.0f;
    style.opacity = 0.6f;
    style.contourWidthPx = 1.5f;
    for (const glm::vec3 eye : {glm::vec3(0.0f, 0.0f, 10.0f), glm::vec3(-3.0f, 7.0f, 4.5f)}) {
        Camera c = camera();
        c.eye = eye;
        const auto culled = render(style, sphere, "outward", c);
        const auto frontCulled = render(style, inward, "inward", c);
        const auto unculled = render(style, doubled, "doubled", c);
        int covered = 0;
        for (int y = 0; y < 128; ++y) {
            for (int x = 0; x < 128; ++x) {
                covered += culled.depthAt(x, y) < EMPTY_DEPTH ? 1 : 0;
                ASSERT_EQ(culled.depthAt(x, y), unculled.depthAt(x, y)) << x << "," << y;
                // Reversed triangles interpolate in another order: rounding.
                ASSERT_NEAR(frontCulled.depthAt(x, y), unculled.depthAt(x, y), 1.0e-4f)
                    << x << "," << y;
                for (int k = 0; k < 4; ++k) {
                    ASSERT_NEAR(frontCulled.image.view().pixel(x, y)[k],
                                unculled.image.view().pixel(x, y)[k], 1)
                        << x << "," << y;
                }
            }
        }
        EXPECT_GT(covered, 1000);
        EXPECT_EQ(test::differingPixels(culled.image, unculled.image), 0u);
    }
}

TEST_F(SurfaceRendererGLTest, CameraInsideAClosedSurfaceStillSeesIt) {
    // From inside, only back faces are there to see: culling must be off.
    Camera inside = camera();
    inside.eye = {0.3f, -0.2f, 0.5f};
    inside.target = {0.0f, 0.0f, -1.0f};
    SurfaceStyle style;
    style.contourWidthPx = 0.0f;
    const auto result = render(style, sphere, "ball-v1", inside);
    for (const auto& [x, y] : {std::pair{64, 64}, std::pair{2, 2}, std::pair{125, 90}}) {
        EXPECT_LT(result.depthAt(x, y), 4.0f) << x << "," << y << ": the sphere all round";
    }
}

TEST(SurfaceRendererTest, HiddenFacesOnlyWhenTheBoxIsWhollyBeyondTheNearPlane) {
    const Bounds box{{-1.0f, -1.0f, -1.0f}, {1.0f, 1.0f, 1.0f}};
    Camera c;
    c.eye = {0.0f, 0.0f, 5.0f};
    c.target = glm::vec3(0.0f);
    const FrameView outside = makeReversedZFrameView(c, 1.0f, glm::vec3(0.0f), 1.8f);
    EXPECT_EQ(SurfaceRenderer::hiddenFaces(MeshWinding::Outward, box, outside), FaceCulling::Back);
    EXPECT_EQ(SurfaceRenderer::hiddenFaces(MeshWinding::Inward, box, outside), FaceCulling::Front);
    EXPECT_EQ(SurfaceRenderer::hiddenFaces(MeshWinding::Unknown, box, outside), FaceCulling::None);

    // The eye inside the box, or outside it with the near plane cutting it.
    c.eye = {0.0f, 0.0f, 0.9f};
    const FrameView inside = makeReversedZFrameView(c, 1.0f, glm::vec3(0.0f), 1.8f);
    EXPECT_EQ(SurfaceRenderer::hiddenFaces(MeshWinding::Outward, box, inside), FaceCulling::None);
    FrameView cut = outside;
    cut.depth.nearPlane = 4.5f;
    EXPECT_EQ(SurfaceRenderer::hiddenFaces(MeshWinding::Outward, box, cut), FaceCulling::None);
    // A corner at the side of the eye, beside the view direction.
    c.eye = {1.5f, 0.0f, 0.0f};
    c.target = {1.5f, 0.0f, -5.0f};
    const FrameView beside = makeReversedZFrameView(c, 1.0f, glm::vec3(0.0f), 1.8f);
    EXPECT_EQ(SurfaceRenderer::hiddenFaces(MeshWinding::Outward, box, beside), FaceCulling::None);

    // A mirrored view swaps which faces point away.
    FrameView mirrored = outside;
    mirrored.view = glm::scale(glm::mat4(1.0f), glm::vec3(-1.0f, 1.0f, 1.0f)) * outside.view;
    EXPECT_EQ(SurfaceRenderer::hiddenFaces(MeshWinding::Outward, box, mirrored),
              FaceCulling::Front);
    // Broken input culls nothing.
    FrameView broken = outside;
    broken.view[3][2] = std::numeric_limits<float>::quiet_NaN();
    EXPECT_EQ(SurfaceRenderer::hiddenFaces(MeshWinding::Outward, box, broken), FaceCulling::None);
}

} // namespace
} // namespace marion
