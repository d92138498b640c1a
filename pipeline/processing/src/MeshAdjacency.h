#pragma once
// Private to the surface-processing code: input checks and the vertex
// adjacency that measures, smoothing and simplification share. Adjacency is
// built by counting sort over the faces (linear time, no map of every edge).

#include <marion/data/Mesh.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace marion::detail {

// Throws DataError, naming `caller`, unless the index count is a multiple of
// three, every index names a vertex, there are fewer than 2^32 triangles and
// every position is finite (normals are not looked at).
void checkMeshInput(const Mesh& mesh, const char* caller);

// The faces around each vertex: face f is listed once under each distinct
// vertex it has, in increasing order of f.
struct VertexFaces {
    std::vector<std::uint32_t> offsets; // vertexCount() + 1 entries
    std::vector<std::uint32_t> faces;

    [[nodiscard]] std::span<const std::uint32_t> of(std::size_t v) const noexcept {
        return {faces.data() + offsets[v], faces.data() + offsets[v + 1]};
    }
};

// The distinct neighbours of each vertex, and for each vertex-neighbour edge
// the number of faces that hold it (2 on a closed 2-manifold, 1 on a boundary).
struct VertexNeighbours {
    std::vector<std::uint32_t> offsets; // vertexCount() + 1 entries
    std::vector<std::uint32_t> vertices;
    std::vector<std::uint32_t> faceCounts; // parallel to vertices

    [[nodiscard]] std::size_t begin(std::size_t v) const noexcept { return offsets[v]; }
    [[nodiscard]] std::size_t end(std::size_t v) const noexcept { return offsets[v + 1]; }
};

// Adjacency of a mesh that passed checkMeshInput().
[[nodiscard]] VertexFaces buildVertexFaces(const Mesh& mesh);
[[nodiscard]] VertexNeighbours buildVertexNeighbours(const Mesh& mesh, const VertexFaces& faces);

} // namespace marion::detail
