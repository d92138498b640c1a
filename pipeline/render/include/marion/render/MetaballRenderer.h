#pragma once
// Fibre layers (mitochondria, microtubules) as screen-space metaballs (paper
// §5.2, Fig. 8-9): a sphere impostor per centre-line vertex (those closer
// than the frame needs left out), drawn a run of a few spheres per quad
// (SphereRuns.h) and ray-cast into a G-buffer of
// normal, linear depth, fibre id and arc length, so overlapping spheres form
// their union; a separable trilateral blur of the normals
// (spatial Gaussian x depth similarity x same fibre, and nearness along the
// fibre) melts the spheres of one fibre into a smooth tube without melting
// separate fibres, or one fibre's parts that lie far apart in depth or along
// the fibre, into each other; then deferred illustrative shading.

#include <marion/core/Export.h>
#include <marion/data/FibreSet.h>
#include <marion/gl/FrameGraph.h>
#include <marion/render/LayerPasses.h>

#include <string>

namespace marion {

class MARION_EXPORT MetaballRenderer {
public:
    // Adds the passes of fibre layer `layer`: "<layer>.impostors",
    // "<layer>.blur.horizontal" and "<layer>.blur.vertical+shading" (the
    // blur's vertical pass shades its result at once), or "<layer>.shading"
    // alone when style.blurRadiusPx is 0; each with
    // PassInfo{name, layer, ""}. The GPU copy of `fibres` is made now, once
    // per context, under dataset ID "fibres/" + key (key identifies the data
    // version), so `fibres` need not outlive the call. Style values outside
    // their range are clamped (NaN to 0; the blur to 32 px, the
    // level-of-detail tolerance to 4 px). Returns the layer's output: shaded
    // colour, and the impostors' linear depth. Throws GlError when the
    // upload fails, ResourceConflict when the ID holds another type; aborts
    // when frame.view is not reversed-Z.
    [[nodiscard]] static LayerOutput addPasses(FrameGraph& graph, const LayerFrame& frame,
                                               const std::string& layer, const std::string& key,
                                               const FibreSet& fibres, const FibreStyle& style);
};

} // namespace marion
