#pragma once
// The order of a surface's triangles and vertices, for the GPU: it changes
// nothing that is drawn, only how often the vertex shader runs for the same
// vertex and how well vertex fetches hit memory (bench/README.md, "Mesh
// libraries").

#include <marion/core/Export.h>
#include <marion/data/Mesh.h>

namespace marion {

// Reorders the triangles of `mesh` for a GPU's post-transform vertex cache
// (meshoptimizer's meshopt_optimizeVertexCache), then its vertices in order
// of first use by those triangles (meshopt_optimizeVertexFetchRemap), normals
// with their positions. The result has the same triangles, each with its
// corners in the same order (so the same winding), and the same vertices;
// vertices no triangle uses go last, in their old order. On cell06's 120k-
// triangle membrane it takes the vertices transformed per triangle (ACMR,
// FIFO cache of 16) from 1.00 to 0.67, in about 20 ms.
// Throws DataError for a mesh with an index out of range, a non-finite
// position, or normals that are neither none nor one per vertex.
MARION_EXPORT void optimizeVertexOrder(Mesh& mesh);

} // namespace marion
