// The first golden image: the shaded sphere at the default camera.
#include "GlTest.h"
#include "GoldenImage.h"

#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scene/SphereScene.h>

#include <gtest/gtest.h>

namespace marion {
namespace {

using SphereGoldenGLTest = test::GLTest;

TEST_F(SphereGoldenGLTest, ShadedSphere) {
    ResourceManager resources(projectShaders());
    SphereScene scene(resources, 5);
    const Image image = readColour(scene.render({{320, 180}, SphereScene::defaultCamera()}));
    EXPECT_TRUE(test::matchesGolden(image.view(), "sphere"));
}

TEST_F(SphereGoldenGLTest, ShadedSphereFromAbove) {
    ResourceManager resources(projectShaders());
    SphereScene scene(resources, 2); // coarse: the silhouette shows the tessellation
    Camera camera = SphereScene::defaultCamera();
    camera.eye = {1.5f, 3.0f, 2.0f};
    const Image image = readColour(scene.render({{160, 160}, camera}));
    EXPECT_TRUE(test::matchesGolden(image.view(), "sphere-coarse-above"));
}

} // namespace
} // namespace marion
