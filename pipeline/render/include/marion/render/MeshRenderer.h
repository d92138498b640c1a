#pragma once
// Shaded opaque surfaces: Blinn-Phong with a key, fill and rim light in
// linear colour, written to the target as sRGB. The first vertical slice;
// the illustrative surface style (Fresnel, contours) builds on it.

#include <marion/core/Export.h>
#include <marion/gl/RenderTarget.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/Camera.h>
#include <marion/render/GpuMesh.h>

#include <glm/vec3.hpp>

namespace marion {

struct SurfaceMaterial {
    glm::vec3 baseColour{0.80f, 0.33f, 0.25f}; // linear RGB
    float ambient = 0.12f;
    float specular = 0.35f;
    float shininess = 48.0f;
};

class MARION_EXPORT MeshRenderer {
public:
    // Uses (and creates on first use) the program "surface/shaded" in `resources`.
    explicit MeshRenderer(ResourceManager& resources);

    // Draws `mesh` into `target` (it binds it) with depth testing, seen
    // through `frame`; does not clear.
    void draw(const GpuMesh& mesh, const FrameView& frame, const SurfaceMaterial& material,
              const RenderTarget& target);

private:
    ResourceManager& mResources;
};

} // namespace marion
