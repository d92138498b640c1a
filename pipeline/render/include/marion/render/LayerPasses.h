#pragma once
// What every layer renderer shares (paper §3.3): each visible layer adds its
// passes to the frame graph and hands the compositor one premultiplied,
// linear RGBA16F colour texture and one R32F texture of linear depth (µm
// along the view axis; EMPTY_DEPTH where the layer covers nothing). The
// compositor sorts those per pixel (§5.3). Styles are plain values derived
// from the scene's parameters, so renderers know nothing of the schema.

#include <marion/core/Export.h>
#include <marion/gl/FrameGraph.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/Camera.h>

#include <glm/vec3.hpp>

#include <string>

namespace marion {

// Linear depth written where a layer has no fragment: sorts behind everything.
inline constexpr float EMPTY_DEPTH = 1.0e30f;

// One frame as every layer renderer sees it.
struct LayerFrame {
    FrameView view;             // reversed-Z, clip z in [0, 1]
    Extent size;                // of every layer texture
    ResourceManager& resources; // this context's programs and GPU datasets
};

struct LayerOutput {
    FrameResource colour; // RGBA16F, linear, premultiplied by alpha
    FrameResource depth;  // R32F linear depth in µm
    // Where the layer can show, with the reach of its passes' reads around
    // it: a frame's render area (FrameGraph::setRenderArea) must hold it.
    // Outside it the layer is empty (transparent, EMPTY_DEPTH).
    PixelRect footprint;
};

struct SurfaceStyle {
    glm::vec3 colour{0.8f, 0.5f, 0.4f}; // linear RGB
    float opacity = 1.0f;               // 0 hides the layer (no pass runs)
    float fresnel = 0.0f;               // rim exponent: 0 flat, larger = clearer middle
    float contourWidthPx = 1.5f;        // 0: no contour pass
    glm::vec3 contourColour{0.05f, 0.04f, 0.04f};
    float tone = 0.0f;        // 0..1 warm/cool illustration tone
    float haloWidthPx = 0.0f; // 0: no halo
    glm::vec3 haloColour{1.0f, 1.0f, 1.0f};
};

struct FibreStyle {
    glm::vec3 colour{0.3f, 0.75f, 0.35f};
    float opacity = 1.0f;
    float sphereRadiusUm = 0.15f; // metaball sphere per centre-line vertex; 0 hides
    float blurRadiusPx = 6.0f;    // trilateral normal blur; 0 skips the blur passes
    float lodTolerancePx =
        0.0f; // how far the outline may move where spheres are skipped; 0 draws all
};

struct VolumeStyle {
    glm::vec3 colour{0.7f, 0.45f, 0.9f};
    float opacity = 1.0f;
    float window = 1.0f;           // of the normalised intensity range, (0, 1]
    float level = 0.5f;            // centre of the window, [0, 1]
    float stepUm = 0.1f;           // ray-marching step
    float surfaceThreshold = 0.5f; // accumulated opacity where the layer's depth is taken
};

} // namespace marion
