#include "MeshAdjacency.h"

#include <marion/core/Error.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace marion::detail {

void checkMeshInput(const Mesh& mesh, const char* caller) {
    const std::string who = std::string(caller) + "(): ";
    if (mesh.indices.size() % 3 != 0) {
        throw DataError(who + "mesh has " + std::to_string(mesh.indices.size()) +
                        " indices, which is not a whole number of triangles");
    }
    // Adjacency offsets are 32-bit: three entries per triangle must fit.
    if (mesh.indices.size() > std::numeric_limits<std::uint32_t>::max()) {
        throw DataError(who + "mesh has " + std::to_string(mesh.triangleCount()) +
                        " triangles, more than surface processing handles");
    }
    const std::size_t vertexCount = mesh.vertexCount();
    mesh.indices.forEachBlock([&](std::span<const std::uint32_t> block, std::size_t first) {
        for (std::size_t i = 0; i < block.size(); ++i) {
            if (block[i] >= vertexCount) {
                throw DataError(who + "mesh index " + std::to_string(first + i) + " (triangle " +
                                std::to_string((first + i) / 3) + ") is " +
                                std::to_string(block[i]) + " but there are only " +
                                std::to_string(vertexCount) + " vertices");
            }
        }
    });
    mesh.positions.forEachBlock([&](std::span<const glm::vec3> block, std::size_t first) {
        for (std::size_t i = 0; i < block.size(); ++i) {
            const glm::vec3& p = block[i];
            if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
                throw DataError(who + "mesh vertex " + std::to_string(first + i) +
                                " has a non-finite coordinate");
            }
        }
    });
}

VertexFaces buildVertexFaces(const Mesh& mesh) {
    const std::size_t vertexCount = mesh.vertexCount();
    const std::size_t faceCount = mesh.triangleCount();
    VertexFaces out;
    out.offsets.assign(vertexCount + 1, 0);
    // A face with a repeated index is listed once under that vertex.
    const auto forDistinct = [&mesh](std::size_t f, auto&& visit) {
        const std::uint32_t a = mesh.indices[3 * f];
        const std::uint32_t b = mesh.indices[3 * f + 1];
        const std::uint32_t c = mesh.indices[3 * f + 2];
        visit(a);
        if (b != a) {
            visit(b);
        }
        if (c != a && c != b) {
            visit(c);
        }
    };
    for (std::size_t f = 0; f < faceCount; ++f) {
        forDistinct(f, [&out](std::uint32_t v) { ++out.offsets[v + 1]; });
    }
    for (std::size_t v = 0; v < vertexCount; ++v) {
        out.offsets[v + 1] += out.offsets[v];
    }
    out.faces.resize(out.offsets[vertexCount]);
    std::vector<std::uint32_t> cursor(out.offsets.begin(), out.offsets.end() - 1);
    for (std::size_t f = 0; f < faceCount; ++f) {
        forDistinct(
            f, [&](std::uint32_t v) { out.faces[cursor[v]++] = static_cast<std::uint32_t>(f); });
    }
    return out;
}

VertexNeighbours buildVertexNeighbours(const Mesh& mesh, const VertexFaces& faces) {
    const std::size_t vertexCount = mesh.vertexCount();
    VertexNeighbours out;
    out.offsets.assign(vertexCount + 1, 0);
    out.vertices.reserve(faces.faces.size());
    out.faceCounts.reserve(faces.faces.size());
    std::vector<std::uint32_t> ring;
    for (std::size_t v = 0; v < vertexCount; ++v) {
        ring.clear();
        for (const std::uint32_t f : faces.of(v)) {
            const std::uint32_t a = mesh.indices[3 * std::size_t{f}];
            const std::uint32_t b = mesh.indices[3 * std::size_t{f} + 1];
            const std::uint32_t c = mesh.indices[3 * std::size_t{f} + 2];
            if (a != v) {
                ring.push_back(a);
            }
            if (b != v && b != a) {
                ring.push_back(b);
            }
            if (c != v && c != a && c != b) {
                ring.push_back(c);
            }
        }
        std::sort(ring.begin(), ring.end());
        for (std::size_t i = 0; i < ring.size();) {
            std::size_t j = i;
            while (j < ring.size() && ring[j] == ring[i]) {
                ++j;
            }
            out.vertices.push_back(ring[i]);
            out.faceCounts.push_back(static_cast<std::uint32_t>(j - i));
            i = j;
        }
        out.offsets[v + 1] = static_cast<std::uint32_t>(out.vertices.size());
    }
    return out;
}

} // namespace marion::detail
