#pragma once
// Screen-space effects on the composited layers (paper §3.4): ambient
// occlusion, depth of field and fog. Each reads the composite (premultiplied
// linear RGBA16F colour, not yet over the background, and R32F linear depth in
// µm with EMPTY_DEPTH where no layer covers the pixel) and returns a new
// colour of the same size. An effect that is off is simply not added.
//
// Recommended order: ambient occlusion, fog, depth of field. AO shades the
// surfaces; fog belongs to the scene's radiance between a surface and the
// lens; the lens blurs last, so a defocused edge is not given back a sharp
// fog silhouette by a depth that is itself not blurred.
//
// Steps that work pixel by pixel need no pass of their own: the frame's last
// effect can present the frame itself (given a PresentTarget: its pass name
// gets "+present" and it returns no colour), and fog can follow the ambient
// occlusion in its blur pass ("+fog"). Nothing changes but one full-frame
// write and read less per fused step.

#include <marion/composite/Present.h>
#include <marion/core/Export.h>
#include <marion/gl/FrameGraph.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/Camera.h>

#include <glm/vec3.hpp>

#include <optional>

namespace marion {

struct EffectFrame {
    FrameView view; // reversed-Z projection (clip z in [0, 1]), eye, depth range
    Extent size;    // of the composite
    ResourceManager& resources;
    glm::vec3 focusUm; // world point depth of field focuses on by default (the camera target)
};

// Exponential fog over the scene's depth range with `density` in (0, 1],
// towards `colourLinear` (rgb' = rgb (1 - f) + fog alpha f, so background
// pixels stay).
struct FogSettings {
    float density = 0.0f;
    glm::vec3 colourLinear{0.0f};
};

// Adds "effects.ambient_occlusion" (obscurance from the depth alone, `samples`
// taps in 1..64 within `radiusUm` of view space) and
// "effects.ambient_occlusion.blur" (a depth-aware blur of that term, which
// darkens rgb by up to `strength` in (0, 1]); background pixels are copied.
// With `fog` the blur pass applies it after the occlusion; with `present`
// it presents the frame. Returns the new colour (invalid when presented).
// Aborts on arguments outside those ranges.
[[nodiscard]] MARION_EXPORT FrameResource
addAmbientOcclusion(FrameGraph& graph, const EffectFrame& frame, FrameResource colour,
                    FrameResource depth, float strength, int samples, float radiusUm,
                    const std::optional<FogSettings>& fog = std::nullopt,
                    const std::optional<PresentTarget>& present = std::nullopt);

// Adds "effects.depth_of_field": a gather of `samples` (1..64) taps on a
// golden-angle spiral, each weighted by whether its own circle of confusion
// (thin lens, scaled by `strength` in (0, 1]) reaches the pixel. Focuses at
// view-axis depth `focusUm`, or at the depth of frame.focusUm when
// `focusUm` <= 0. With `present` it presents the frame. Returns the new
// colour (invalid when presented). When `graph` has a render area, it grows
// that by the blur's reach, so add it after the area is set. Aborts on
// arguments outside those ranges.
[[nodiscard]] MARION_EXPORT FrameResource
addDepthOfField(FrameGraph& graph, const EffectFrame& frame, FrameResource colour,
                FrameResource depth, float strength, int samples, float focusUm,
                const std::optional<PresentTarget>& present = std::nullopt);

// Adds "effects.fog" (FogSettings). With `present` it presents the frame.
// Returns the new colour (invalid when presented). Aborts on a density
// outside (0, 1] or a colour that is not finite.
[[nodiscard]] MARION_EXPORT FrameResource
addFog(FrameGraph& graph, const EffectFrame& frame, FrameResource colour, FrameResource depth,
       const FogSettings& fog, const std::optional<PresentTarget>& present = std::nullopt);

} // namespace marion
