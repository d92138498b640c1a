#include <marion/core/Error.h>
#include <marion/data/Mesh.h>
#include <marion/gl/OpenGL.h>
#include <marion/render/GpuMesh.h>
#include <marion/scene/SphereScene.h>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

#include <cmath>
#include <memory>
#include <string>

namespace marion {
namespace {

// The largest frame a request may ask for; the GL limits are checked again
// when the render target is made.
constexpr int MAX_EXTENT = 8192;

// Background of the illustration, sRGB-encoded like the shaded output.
constexpr float BACKGROUND[4] = {0.105f, 0.118f, 0.149f, 1.0f};

const RenderTargetDesc FRAME{{TextureFormat::RGBA8}, TextureFormat::Depth24, 1.0f};

constexpr float SPHERE_RADIUS = 1.0f;

} // namespace

SphereScene::SphereScene(ResourceManager& resources, int subdivisions)
    : mResources(resources)
    , mRenderer(resources)
    , mSubdivisions(subdivisions) {
    if (subdivisions != AUTO_SUBDIVISIONS && (subdivisions < 0 || subdivisions > 8)) {
        throw ConfigError("sphere subdivisions must be 0..8, not " + std::to_string(subdivisions));
    }
}

const RenderTarget& SphereScene::render(const FrameRequest& request) {
    if (request.size.width < 1 || request.size.height < 1 || request.size.width > MAX_EXTENT ||
        request.size.height > MAX_EXTENT) {
        throw ConfigError("frame size " + std::to_string(request.size.width) + "x" +
                          std::to_string(request.size.height) + " is outside 1x1.." +
                          std::to_string(MAX_EXTENT) + "x" + std::to_string(MAX_EXTENT));
    }
    request.camera.validate();

    const int subdivisions = subdivisionsFor(request);
    const std::string meshId = "sphere/mesh/" + std::to_string(subdivisions);
    const GpuMesh& mesh = mResources.dataset<GpuMesh>(
        meshId, [subdivisions] { return std::make_unique<GpuMesh>(makeIcosphere(subdivisions)); });

    mResources.setOutputSize(request.size);
    const RenderTarget& target = mResources.renderTarget("sphere/frame", FRAME);
    target.bindForDrawing();
    glDepthMask(GL_TRUE);
    glClearNamedFramebufferfv(target.framebuffer().id(), GL_COLOR, 0, BACKGROUND);
    const float farDepth = 1.0f;
    glClearNamedFramebufferfv(target.framebuffer().id(), GL_DEPTH, 0, &farDepth);
    const float aspect =
        static_cast<float>(request.size.width) / static_cast<float>(request.size.height);
    const FrameView frame = makeFrameView(request.camera, aspect, glm::vec3(0.0f), SPHERE_RADIUS);
    mRenderer.draw(mesh, frame, SurfaceMaterial{}, target);
    return target;
}

int SphereScene::subdivisionsFor(const FrameRequest& request) const {
    if (mSubdivisions != AUTO_SUBDIVISIONS) {
        return mSubdivisions;
    }
    const float distance = glm::length(request.camera.eye); // the sphere sits at the origin
    if (distance <= SPHERE_RADIUS) {
        return 0; // inside: only back faces, which are culled
    }
    // Radius of the sphere's outline on screen: the tangent of its angular
    // radius over the tangent of half the vertical field of view.
    const double angular =
        std::asin(static_cast<double>(SPHERE_RADIUS) / static_cast<double>(distance));
    const double halfFov = glm::radians(static_cast<double>(request.camera.fovDeg)) * 0.5;
    const double radiusPx = std::tan(angular) / std::tan(halfFov) * request.size.height * 0.5;
    return icosphereSubdivisionsFor(MAX_SILHOUETTE_ERROR_PX / radiusPx);
}

Camera SphereScene::defaultCamera() {
    Camera camera;
    // Half the frame height at the sphere is tan(20 deg) * 4.12 = 1.5 radii.
    camera.eye = {0.0f, 0.0f, 4.12f};
    camera.target = {0.0f, 0.0f, 0.0f};
    camera.up = {0.0f, 1.0f, 0.0f};
    camera.fovDeg = 40.0f;
    return camera;
}

} // namespace marion
