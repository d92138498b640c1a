#pragma once
// Surface layers (membrane, nucleus) in the illustrator's style (paper §3.3,
// Fig. 8): Fresnel shading, so a membrane is clear in the middle and dense
// at its rim; contours from a Sobel operator on the layer's depth, so folds
// inside the silhouette are outlined too; an optional warm-to-cool tone for a
// less synthetic look (the paper's nucleus); an optional halo.

#include <marion/core/Export.h>
#include <marion/data/Mesh.h>
#include <marion/processing/MeshMeasures.h>
#include <marion/render/Camera.h>
#include <marion/render/LayerPasses.h>

#include <string>

namespace marion {

// Which triangles the surface pass leaves out.
enum class FaceCulling { None, Back, Front };

class MARION_EXPORT SurfaceRenderer {
public:
    // The faces that can be culled without changing a pixel: those facing
    // into a mesh whose closed pieces all face one way (`winding`), when the
    // whole of `bounds` lies beyond the near plane of `view`. Then the eye and
    // the near plane's cut lie outside the enclosed volume, and the nearest
    // surface along every ray faces the eye. None otherwise (an open or mixed
    // mesh, the eye inside the box, the near plane through it), and on a
    // view that mirrors the frame's handedness the faces swap.
    [[nodiscard]] static FaceCulling hiddenFaces(MeshWinding winding, const Bounds& bounds,
                                                 const FrameView& view) noexcept;

    // Adds "<layer>.surface" and, when style.contourWidthPx or
    // style.haloWidthPx is above 0, "<layer>.contour". The mesh's GPU copy is
    // made once per context under dataset ID "mesh/" + key. An empty mesh
    // gives an empty layer.
    [[nodiscard]] static LayerOutput addPasses(FrameGraph& graph, const LayerFrame& frame,
                                               const std::string& layer, const std::string& key,
                                               const Mesh& mesh, const SurfaceStyle& style);
};

} // namespace marion
