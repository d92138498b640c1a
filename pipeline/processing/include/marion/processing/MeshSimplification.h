#pragma once
// Simplification of triangle surfaces (paper §3.2): an iso-surface of a
// 1024 x 1024 x 58 cell has millions of triangles; the illustrator chooses
// how many the rendered layer may keep.

#include <marion/core/Export.h>
#include <marion/data/Mesh.h>

#include <cstddef>

namespace marion {

// Quadric edge collapse (M. Garland, P. S. Heckbert, "Surface simplification
// using quadric error metrics", SIGGRAPH 1997; area-weighted plane quadrics,
// each collapse moving to the point of least error) down to at most
// `targetTriangles`, or as close as the constraints allow: a collapse must
// pass the link condition (Dey et al. 1999), so the surface stays a closed
// 2-manifold of the same genus; it may not turn a triangle by more than
// about 78 degrees at once, nor to 90 degrees or more from its normal in the
// input, nor make one degenerate, so none flips. Vertices on
// boundary or non-manifold edges, in triangles with a repeated index, or
// with more than one fan of triangles never move. Unreferenced vertices are
// dropped; normals are recomputed (computeVertexNormals). A mesh of at most
// `targetTriangles` triangles is returned unchanged.
// Throws DataError for a mesh with an index out of range or a non-finite position.
[[nodiscard]] MARION_EXPORT Mesh simplifyMesh(const Mesh& mesh, std::size_t targetTriangles);

} // namespace marion
