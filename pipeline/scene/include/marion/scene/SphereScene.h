#pragma once
// The first rendered frame: one shaded sphere on the illustration background.
// It exercises the whole path a cell's frame takes (resources, shaders, a
// render target, read-back) before there is a cell.

#include <marion/core/Export.h>
#include <marion/gl/RenderTarget.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/Camera.h>
#include <marion/render/MeshRenderer.h>

namespace marion {

struct FrameRequest {
    Extent size{640, 360};
    Camera camera;
};

class MARION_EXPORT SphereScene {
public:
    // Tessellate each frame as finely as its size and camera need.
    static constexpr int AUTO_SUBDIVISIONS = -1;
    // The silhouette may deviate this far from the true sphere, in pixels,
    // when subdivisions are chosen automatically.
    static constexpr double MAX_SILHOUETTE_ERROR_PX = 0.25;

    // Renders the unit sphere into `resources`, tessellated with a fixed
    // `subdivisions` (0..8) or AUTO_SUBDIVISIONS. Throws ConfigError otherwise.
    explicit SphereScene(ResourceManager& resources, int subdivisions = AUTO_SUBDIVISIONS);

    // Renders a frame into the render target "sphere/frame" and returns it.
    // Throws ConfigError for an invalid camera or size.
    [[nodiscard]] const RenderTarget& render(const FrameRequest& request);

    // The tessellation render() uses for `request`: the fixed level, or the
    // fewest subdivisions that keep the silhouette within
    // MAX_SILHOUETTE_ERROR_PX of the true sphere at the request's size.
    [[nodiscard]] int subdivisionsFor(const FrameRequest& request) const;

    // Where the default camera looks from: the sphere fills about two thirds
    // of the frame height.
    [[nodiscard]] static Camera defaultCamera();

private:
    ResourceManager& mResources;
    MeshRenderer mRenderer;
    int mSubdivisions;
};

} // namespace marion
