#pragma once
// Measures of triangle surfaces (paper §3.2): area, enclosed volume and the
// topology checks that tell whether a mesh is closed, plus the vertex normals
// the illustrative renderers shade with.

#include <marion/core/Export.h>
#include <marion/data/Mesh.h>

#include <cstddef>

namespace marion {

struct MeshMeasures {
    double areaUm2 = 0.0;                // sum of the triangle areas
    double volumeUm3 = 0.0;              // signed: positive when wound counter-clockwise outside
    std::size_t boundaryEdges = 0;       // edges of exactly one triangle
    std::size_t nonManifoldEdges = 0;    // edges of more than two triangles
    std::size_t degenerateTriangles = 0; // repeated index or (almost) zero area
    bool watertight = true;              // boundaryEdges == 0 && nonManifoldEdges == 0
};

// Area, volume (divergence theorem over the triangles) and edge topology of
// `mesh`, in the units of its positions. Throws DataError when an index is out
// of range, the index count is not a multiple of 3 or a position is not finite.
[[nodiscard]] MARION_EXPORT MeshMeasures measureMesh(const Mesh& mesh);

// Which way the triangles of a closed mesh face, for back-face culling.
enum class MeshWinding {
    Outward, // every piece closed, wound consistently, enclosing positive volume
    Inward,  // the same, every piece enclosing negative volume
    Unknown, // open, inconsistently wound, degenerate, or pieces of both signs
};

// Outward when each edge-connected piece of `mesh` is closed and consistently
// wound (every directed edge used by exactly one triangle, its reverse by
// exactly one other) and encloses positive signed volume, so that from any
// point outside the enclosed volume the nearest surface faces the viewer
// (counter-clockwise in the GL convention); Inward when every piece encloses
// negative volume. A hollow shell (an inner piece of opposite sign) is
// Unknown too: answers only what is certain. Throws DataError like
// measureMesh().
[[nodiscard]] MARION_EXPORT MeshWinding closedWinding(const Mesh& mesh);

// Replaces the normals with area-weighted averages of the face normals, unit
// length. Vertices with no area around them (zero-area triangles, isolated
// vertices) take the mean of their neighbours' normals, or failing that the
// direction from the mesh's centroid, or +z: every normal is finite and unit.
// Throws DataError like measureMesh().
MARION_EXPORT void computeVertexNormals(Mesh& mesh);

} // namespace marion
