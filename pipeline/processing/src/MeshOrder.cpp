#include "MeshAdjacency.h"

#include <marion/core/Error.h>
#include <marion/processing/MeshOrder.h>

#include <cstdint>
#include <meshoptimizer.h>
#include <string>
#include <utility>
#include <vector>

namespace marion {

void optimizeVertexOrder(Mesh& mesh) {
    detail::checkMeshInput(mesh, "optimizeVertexOrder");
    if (!mesh.normals.empty() && mesh.normals.size() != mesh.positions.size()) {
        throw DataError("optimizeVertexOrder(): mesh has " + std::to_string(mesh.normals.size()) +
                        " normals for " + std::to_string(mesh.positions.size()) + " vertices");
    }
    if (mesh.triangleCount() == 0) {
        return;
    }
    const std::size_t vertexCount = mesh.vertexCount();
    const std::vector<unsigned int> indices(mesh.indices.begin(), mesh.indices.end());
    std::vector<unsigned int> ordered(indices.size());
    meshopt_optimizeVertexCache(ordered.data(), indices.data(), indices.size(), vertexCount);
    std::vector<unsigned int> newIndex(vertexCount);
    std::size_t next = meshopt_optimizeVertexFetchRemap(newIndex.data(), ordered.data(),
                                                        ordered.size(), vertexCount);
    for (unsigned int& v : newIndex) {
        if (v == ~0u) { // used by no triangle
            v = static_cast<unsigned int>(next++);
        }
    }
    const auto move = [&newIndex, vertexCount](PagedArray<glm::vec3>& values) {
        if (values.empty()) {
            return;
        }
        PagedArray<glm::vec3> moved;
        moved.resize(vertexCount);
        for (std::size_t v = 0; v < vertexCount; ++v) {
            moved[newIndex[v]] = values[v];
        }
        values = std::move(moved);
    };
    move(mesh.positions);
    move(mesh.normals);
    for (std::size_t i = 0; i < ordered.size(); ++i) {
        mesh.indices[i] = newIndex[ordered[i]];
    }
}

} // namespace marion
