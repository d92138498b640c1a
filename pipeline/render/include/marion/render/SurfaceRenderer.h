#pragma once
// Surface layers (membrane, nucleus) in the illustrator's style (paper §3.3,
// Fig. 8): Fresnel shading, so a membrane is clear in the middle and dense
// at its rim; contours from a Sobel operator on the layer's depth, so folds
// inside the silhouette are outlined too; an optional warm-to-cool tone for a
// less synthetic look (the paper's nucleus); an optional halo.

#include <marion/core/Export.h>
#include <marion/data/Mesh.h>
#include <marion/render/LayerPasses.h>

#include <string>

namespace marion {

class MARION_EXPORT SurfaceRenderer {
public:
    // Adds "<layer>.surface" and, when style.contourWidthPx or
    // style.haloWidthPx is above 0, "<layer>.contour". The mesh's GPU copy is
    // made once per context under dataset ID "mesh/" + key. An empty mesh
    // gives an empty layer.
    [[nodiscard]] static LayerOutput addPasses(FrameGraph& graph, const LayerFrame& frame,
                                               const std::string& layer, const std::string& key,
                                               const Mesh& mesh, const SurfaceStyle& style);
};

} // namespace marion
