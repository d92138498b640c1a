// Golden images of the raw-data layer: Gaussian blobs with noise in
// anisotropic voxels, ray cast from two viewpoints.
#include "GlTest.h"
#include "GoldenImage.h"
#include "LayerTestHarness.h"
#include "SyntheticVolume.h"

#include <marion/gl/ResourceManager.h>
#include <marion/render/VolumeRenderer.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

namespace marion {
namespace {

class VolumeGoldenGLTest : public test::GLTest {
protected:
    // The blob volume seen from its centre + `offset` (µm) at 192 x 192.
    static Image renderBlobs(glm::vec3 offset, const VolumeStyle& style) {
        ResourceManager resources(projectShaders());
        const Volume blobs = test::makeBlobVolume();
        Camera camera;
        camera.target = blobs.originUm() + 0.5f * glm::vec3(blobs.dims() - 1) * blobs.voxelSizeUm();
        camera.eye = camera.target + offset;
        camera.fovDeg = 45.0f;
        const FrameView view =
            makeReversedZFrameView(camera, 1.0f, camera.target, 0.5f * glm::length(blobs.sizeUm()));
        return test::renderLayer(resources, {192, 192}, view,
                                 [&](FrameGraph& graph, const LayerFrame& frame) {
                                     return VolumeRenderer::addPasses(graph, frame, "dna", "blobs",
                                                                      blobs, style);
                                 })
            .image;
    }
};

TEST_F(VolumeGoldenGLTest, BlobsFromTheFrontAbove) {
    VolumeStyle style;
    style.level = 0.35f; // the window starts inside the noise floor: a faint haze
    style.window = 0.6f;
    style.stepUm = 0.05f;
    EXPECT_TRUE(
        test::matchesGolden(renderBlobs({2.0f, 5.0f, 11.0f}, style).view(), "volume-blobs-front"));
}

TEST_F(VolumeGoldenGLTest, BlobsFromTheSideThroughTheStack) {
    VolumeStyle style;
    style.colour = {0.35f, 0.7f, 0.95f};
    style.level = 0.45f;
    style.window = 0.5f;
    style.opacity = 0.6f;
    style.stepUm = 0.05f;
    EXPECT_TRUE(
        test::matchesGolden(renderBlobs({-12.0f, -2.0f, 1.5f}, style).view(), "volume-blobs-side"));
}

} // namespace
} // namespace marion
