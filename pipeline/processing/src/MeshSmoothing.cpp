#include "MeshAdjacency.h"

#include <marion/core/Error.h>
#include <marion/processing/MeshMeasures.h>
#include <marion/processing/MeshSmoothing.h>

#include <glm/vec3.hpp>

#include <cmath>
#include <string>
#include <vector>

namespace marion {

void taubinSmooth(Mesh& mesh, int iterations, float lambda, float mu) {
    if (iterations < 0) {
        throw ConfigError("taubinSmooth(): iterations must not be negative, not " +
                          std::to_string(iterations));
    }
    if (!std::isfinite(lambda) || !std::isfinite(mu)) {
        throw ConfigError("taubinSmooth(): lambda and mu must be finite");
    }
    detail::checkMeshInput(mesh, "taubinSmooth");
    if (iterations == 0 || mesh.triangleCount() == 0) {
        return;
    }
    const detail::VertexFaces faces = detail::buildVertexFaces(mesh);
    const detail::VertexNeighbours neighbours = detail::buildVertexNeighbours(mesh, faces);
    const std::size_t vertexCount = mesh.vertexCount();
    // A boundary vertex has only neighbours on one side: the Laplacian would
    // pull it inwards and shrink the hole's rim, so it stays fixed.
    std::vector<std::uint8_t> movable(vertexCount, 0);
    for (std::size_t v = 0; v < vertexCount; ++v) {
        bool manifold = neighbours.begin(v) < neighbours.end(v);
        for (std::size_t n = neighbours.begin(v); n < neighbours.end(v); ++n) {
            manifold = manifold && neighbours.faceCounts[n] == 2;
        }
        movable[v] = manifold ? 1 : 0;
    }

    std::vector<glm::vec3> positions = mesh.positions.toVector();
    std::vector<glm::vec3> next(positions.size());
    const auto step = [&](float factor) {
        for (std::size_t v = 0; v < vertexCount; ++v) {
            if (movable[v] == 0) {
                next[v] = positions[v];
                continue;
            }
            glm::vec3 sum(0.0f);
            for (std::size_t n = neighbours.begin(v); n < neighbours.end(v); ++n) {
                sum += positions[neighbours.vertices[n]];
            }
            const auto count = static_cast<float>(neighbours.end(v) - neighbours.begin(v));
            next[v] = positions[v] + factor * (sum / count - positions[v]);
        }
        positions.swap(next);
    };
    for (int i = 0; i < iterations; ++i) {
        step(lambda);
        step(mu);
    }
    // Factors far outside Taubin's range can blow the positions up; that is
    // bad input, not a reason to hand on infinities.
    for (std::size_t v = 0; v < vertexCount; ++v) {
        const glm::vec3& p = positions[v];
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
            throw ConfigError("taubinSmooth(): lambda " + std::to_string(lambda) + " and mu " +
                              std::to_string(mu) + " made the surface diverge");
        }
    }
    mesh.positions.assign(positions);
    computeVertexNormals(mesh);
}

} // namespace marion
