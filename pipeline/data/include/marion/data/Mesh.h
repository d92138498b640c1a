#pragma once
// A triangle surface mesh: positions, per-vertex normals and indices, three
// per triangle, counter-clockwise when seen from outside. Positions are in
// micrometres for cell data. Stored in paged memory.

#include <marion/core/Export.h>
#include <marion/data/PagedArray.h>

#include <glm/vec3.hpp>

#include <cstddef>
#include <cstdint>

namespace marion {

struct Bounds {
    glm::vec3 min{0.0f};
    glm::vec3 max{0.0f};
    [[nodiscard]] glm::vec3 centre() const noexcept { return (min + max) * 0.5f; }
    // Radius of the sphere around centre() that holds the box.
    [[nodiscard]] MARION_EXPORT float radius() const noexcept;
};

// Axis-aligned bounds of `points`; zero bounds when empty.
[[nodiscard]] MARION_EXPORT Bounds boundsOf(const PagedArray<glm::vec3>& points) noexcept;

struct Mesh {
    PagedArray<glm::vec3> positions;
    PagedArray<glm::vec3> normals; // empty, or one per position
    PagedArray<std::uint32_t> indices;

    [[nodiscard]] std::size_t vertexCount() const noexcept { return positions.size(); }
    [[nodiscard]] std::size_t triangleCount() const noexcept { return indices.size() / 3; }
    // Axis-aligned bounds of the positions; zero bounds when empty.
    [[nodiscard]] MARION_EXPORT Bounds bounds() const noexcept;
    // Throws DataError naming the first broken invariant:
    // index count not a multiple of 3, an index out of range, a normal count
    // that differs from the position count, or a non-finite coordinate.
    MARION_EXPORT void validate() const;
};

// The centroid of the solid a closed surface encloses (signed tetrahedra),
// or of its vertices when it encloses no volume; 0 for an empty mesh.
[[nodiscard]] MARION_EXPORT glm::vec3 solidCentroid(const Mesh& surface) noexcept;

// A geodesic sphere: an icosahedron whose triangles are split in four
// `subdivisions` times (0..8), vertices pushed onto the sphere; exact normals.
// 10 * 4^s + 2 vertices, 20 * 4^s triangles. Aborts outside 0..8.
[[nodiscard]] MARION_EXPORT Mesh makeIcosphere(int subdivisions, float radius = 1.0f);

// Largest distance between the icosphere's flat triangles and the true sphere,
// relative to the radius: the tessellation's geometric error. Computed from
// the mesh (costly at high levels); aborts outside 0..8.
[[nodiscard]] MARION_EXPORT double icosphereChordError(int subdivisions);

// The fewest subdivisions (0..8) whose chord error is at most
// `maxRelativeError`, or 8 when none is that fine. Uses a table of
// icosphereChordError, so it costs nothing per frame.
[[nodiscard]] MARION_EXPORT int icosphereSubdivisionsFor(double maxRelativeError) noexcept;

} // namespace marion
