#pragma once
// Surface-mesh files: Wavefront OBJ, PLY (Stanford polygon format, ascii and
// both binary encodings) and legacy VTK POLYDATA. Coordinates come back
// exactly as in the file (unit conversion is the caller's). Polygons are
// triangulated as fans (v0, vi, vi+1), so convex polygons keep their winding.
// Every reader throws IoError when the file cannot be read and DataFileError
// naming the file and the line (text) or byte offset (binary) where it is
// malformed: a bad number, NaN or infinity, an index out of range, a count
// larger than the file could hold (checked before anything is allocated).

#include <marion/core/Export.h>
#include <marion/data/Mesh.h>

#include <filesystem>

namespace marion {

// The mesh in `file`, read by its extension (.obj, .ply, .vtk, any case);
// throws DataFileError for another extension, and as the reader it picks.
[[nodiscard]] MARION_EXPORT Mesh readMesh(const std::filesystem::path& file);

// The mesh of an OBJ file: `v`, `vn` and `f` (v, v/vt, v//vn, v/vt/vn,
// negative indices relative to the vertices so far); texture coordinates,
// groups, materials, lines and points are ignored; `\` continues a line.
// When every face gives normals, a vertex is made per distinct (position,
// normal) pair, in order of first use; when none does, positions are kept as
// in the file and normals are empty; when some do, normals are dropped.
// Throws DataFileError for an unknown statement or a bad number or index.
[[nodiscard]] MARION_EXPORT Mesh readObj(const std::filesystem::path& file);

// The mesh of a PLY 1.0 file: element `vertex` (x, y, z of any numeric type,
// optional nx, ny, nz) and element `face` (list `vertex_indices` or
// `vertex_index`); every other element and property is read past. Throws
// DataFileError for a bad header, truncated data, a bad number or index.
[[nodiscard]] MARION_EXPORT Mesh readPly(const std::filesystem::path& file);

// The mesh of a legacy VTK POLYDATA file (2.0 to 5.1, ASCII or big-endian
// BINARY): POLYGONS and TRIANGLE_STRIPS, with POINT_DATA NORMALS as normals.
// Throws DataFileError for a malformed file, or one with lines but no surface.
[[nodiscard]] MARION_EXPORT Mesh readVtkMesh(const std::filesystem::path& file);

// Writes `mesh` as binary little-endian PLY (float x y z, float nx ny nz when
// it has normals, faces as lists uchar uint vertex_indices), atomically.
// Throws DataError when the mesh is invalid and IoError when it cannot write.
MARION_EXPORT void writePly(const std::filesystem::path& file, const Mesh& mesh);

} // namespace marion
