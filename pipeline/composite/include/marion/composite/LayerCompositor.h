#pragma once
// Order-independent compositing of the layers (paper §5.3): every visible
// layer hands over one premultiplied colour and one linear depth per pixel;
// per pixel the fragments are sorted by depth and blended back to front. A
// membrane drawn around everything ends up on top wherever it is in front,
// which is everywhere it covers when seen from outside the cell, and it is
// sorted like the rest when the camera is inside.

#include <marion/core/Export.h>
#include <marion/gl/FrameGraph.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/LayerPasses.h>

#include <span>

namespace marion {

class MARION_EXPORT LayerCompositor {
public:
    // The most layers one pass composites.
    static constexpr std::size_t MAX_LAYERS = 8;

    // Adds the pass "composite" over `layers` (0..MAX_LAYERS). Returns the
    // composite's premultiplied colour and, as its depth, the nearest layer
    // depth whose alpha reaches 0.2 (EMPTY_DEPTH where none does), for the
    // screen-space effects; its footprint is that of all the layers.
    // Aborts for more than MAX_LAYERS layers.
    [[nodiscard]] static LayerOutput addPass(FrameGraph& graph, ResourceManager& resources,
                                             Extent size, std::span<const LayerOutput> layers);
};

} // namespace marion
