#pragma once
// Where a layer can show in a frame: the rectangle of pixels that its
// geometry's projection can cover. A cell framed whole covers a fraction of
// the frame (its long axis across it, the rest background), and every
// screen-space pass of the frame runs only inside the layers' footprints
// (FrameGraph::setRenderArea). A bounding box's projection is loose for a
// cell seen at an angle, so geometry is bounded by a few boxes that each
// hold one grid cell's points tightly.

#include <marion/core/Export.h>
#include <marion/data/Mesh.h>
#include <marion/data/PagedArray.h>
#include <marion/gl/RenderTarget.h>
#include <marion/render/Camera.h>

#include <glm/vec3.hpp>

#include <span>
#include <vector>

namespace marion {

// The bounds of `points` per cell of a grid of `cellsPerAxis` cells a side
// laid over their bounding box, for the cells that hold any: together they
// hold every point, and no box is larger than the box it refines. One box of
// non-finite bounds when a coordinate is not finite; none for no points.
[[nodiscard]] MARION_EXPORT std::vector<Bounds> clusterBounds(const PagedArray<glm::vec3>& points,
                                                              int cellsPerAxis = 8);

// The pixels of a frame of `size` seen through `view` that anything inside
// the world-space box [lo, hi] can cover (a fragment's centre, with a pixel
// to spare for rounding): the rectangle around its corners' projections.
// The whole frame when the near plane cuts the box (it is then clipped into
// a shape its corners do not bound) or a coordinate is not finite; empty
// when the box is (lo above hi on an axis), lies wholly outside the frame or
// wholly nearer than the near plane.
[[nodiscard]] MARION_EXPORT PixelRect screenFootprint(const FrameView& view, Extent size,
                                                      const glm::vec3& lo,
                                                      const glm::vec3& hi) noexcept;

// The same for everything within `marginUm` of `boxes` (each grown by it):
// the rectangle holding all their footprints.
[[nodiscard]] MARION_EXPORT PixelRect screenFootprint(const FrameView& view, Extent size,
                                                      std::span<const Bounds> boxes,
                                                      float marginUm = 0.0f) noexcept;

} // namespace marion
