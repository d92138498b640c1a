#pragma once
// Helpers shared by the surface-processing suites (IsoSurfaceTest,
// MeshSmoothingTest, MeshSimplificationTest, MeshMeasuresTest): topology
// counted independently of the code under test, and analytic volumes.

#include <marion/data/Mesh.h>
#include <marion/data/Volume.h>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <utility>
#include <vector>

namespace marion::test {

struct Topology {
    std::size_t vertices = 0; // referenced by a triangle
    std::size_t edges = 0;
    std::size_t faces = 0;
    long long euler = 0; // V - E + F
    std::size_t components = 0;
    // Every directed edge appears once and its reverse once: a closed
    // surface wound the same way throughout.
    bool closedAndConsistent = false;
};

inline Topology topologyOf(const Mesh& mesh) {
    Topology topology;
    // Directed edges as (from << 32 | to), sorted: a closed consistent
    // surface has each exactly once, and its reverse once.
    std::vector<std::uint64_t> directed;
    directed.reserve(mesh.indices.size());
    std::vector<std::uint32_t> parent(mesh.vertexCount());
    std::iota(parent.begin(), parent.end(), 0u);
    const auto find = [&parent](std::uint32_t v) {
        while (parent[v] != v) {
            parent[v] = parent[parent[v]];
            v = parent[v];
        }
        return v;
    };
    std::vector<bool> used(mesh.vertexCount(), false);
    for (std::size_t f = 0; f < mesh.triangleCount(); ++f) {
        for (std::size_t e = 0; e < 3; ++e) {
            const std::uint32_t a = mesh.indices[3 * f + e];
            const std::uint32_t b = mesh.indices[3 * f + (e + 1) % 3];
            directed.push_back(std::uint64_t{a} << 32 | b);
            used[a] = true;
            parent[find(a)] = find(b);
        }
    }
    std::sort(directed.begin(), directed.end());
    std::vector<std::uint64_t> undirected;
    undirected.reserve(directed.size());
    topology.closedAndConsistent = true;
    for (std::size_t i = 0; i < directed.size(); ++i) {
        const auto from = static_cast<std::uint32_t>(directed[i] >> 32);
        const auto to = static_cast<std::uint32_t>(directed[i]);
        if (i + 1 < directed.size() && directed[i + 1] == directed[i]) {
            topology.closedAndConsistent = false;
        }
        if (!std::binary_search(directed.begin(), directed.end(), std::uint64_t{to} << 32 | from)) {
            topology.closedAndConsistent = false;
        }
        undirected.push_back(std::uint64_t{std::min(from, to)} << 32 | std::max(from, to));
    }
    std::sort(undirected.begin(), undirected.end());
    topology.edges = static_cast<std::size_t>(std::unique(undirected.begin(), undirected.end()) -
                                              undirected.begin());
    topology.faces = mesh.triangleCount();
    for (std::uint32_t v = 0; v < mesh.vertexCount(); ++v) {
        if (used[v]) {
            ++topology.vertices;
            topology.components += find(v) == v ? std::size_t{1} : std::size_t{0};
        }
    }
    topology.euler = static_cast<long long>(topology.vertices) -
                     static_cast<long long>(topology.edges) +
                     static_cast<long long>(topology.faces);
    return topology;
}

inline bool finite(const glm::vec3& v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// Whether every position is finite and every normal finite and unit.
inline bool finiteWithUnitNormals(const Mesh& mesh) {
    if (mesh.normals.size() != mesh.positions.size()) {
        return false;
    }
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        if (!finite(mesh.positions[v]) || !finite(mesh.normals[v]) ||
            std::abs(glm::length(mesh.normals[v]) - 1.0f) > 1e-5f) {
            return false;
        }
    }
    return true;
}

inline glm::dvec3 faceNormal(const Mesh& mesh, std::size_t f) {
    const glm::dvec3 a(mesh.positions[mesh.indices[3 * f]]);
    const glm::dvec3 b(mesh.positions[mesh.indices[3 * f + 1]]);
    const glm::dvec3 c(mesh.positions[mesh.indices[3 * f + 2]]);
    return glm::cross(b - a, c - a);
}

inline glm::dvec3 faceCentre(const Mesh& mesh, std::size_t f) {
    return (glm::dvec3(mesh.positions[mesh.indices[3 * f]]) +
            glm::dvec3(mesh.positions[mesh.indices[3 * f + 1]]) +
            glm::dvec3(mesh.positions[mesh.indices[3 * f + 2]])) /
           3.0;
}

// A Float32 volume whose voxel (i, j, k) holds field(centre in µm).
template <class Field>
Volume sampledVolume(glm::ivec3 dims, glm::vec3 voxelSize, glm::vec3 origin, Field&& field) {
    Volume volume(dims, VoxelType::Float32, voxelSize, origin);
    auto& voxels = volume.voxels<float>();
    for (int z = 0; z < dims.z; ++z) {
        for (int y = 0; y < dims.y; ++y) {
            for (int x = 0; x < dims.x; ++x) {
                const glm::vec3 p = origin + glm::vec3(x, y, z) * voxelSize;
                voxels[volume.index(x, y, z)] = static_cast<float>(field(p));
            }
        }
    }
    return volume;
}

// A Gaussian blur of a Float32 volume with one σ in µm (so a different σ
// in voxels per axis), zero outside: what the pipeline does before it takes
// the 0.5 level of a mask.
inline Volume gaussianBlurred(const Volume& input, float sigmaUm) {
    Volume out = input;
    const glm::ivec3 dims = input.dims();
    std::vector<float> voxels = input.voxels<float>().toVector();
    for (int axis = 0; axis < 3; ++axis) {
        const double sigma = static_cast<double>(sigmaUm / input.voxelSizeUm()[axis]);
        const int radius = static_cast<int>(std::ceil(3.5 * sigma));
        std::vector<double> kernel(static_cast<std::size_t>(2 * radius + 1));
        double sum = 0.0;
        for (int i = -radius; i <= radius; ++i) {
            const double w = std::exp(-0.5 * i * i / (sigma * sigma));
            const int tap = i + radius;
            kernel[static_cast<std::size_t>(tap)] = w;
            sum += w;
        }
        for (double& w : kernel) {
            w /= sum;
        }
        const int length = dims[axis];
        std::vector<double> line(static_cast<std::size_t>(length));
        glm::ivec3 p(0);
        const int a1 = (axis + 1) % 3;
        const int a2 = (axis + 2) % 3;
        for (p[a2] = 0; p[a2] < dims[a2]; ++p[a2]) {
            for (p[a1] = 0; p[a1] < dims[a1]; ++p[a1]) {
                for (p[axis] = 0; p[axis] < length; ++p[axis]) {
                    line[static_cast<std::size_t>(p[axis])] =
                        static_cast<double>(voxels[out.index(p.x, p.y, p.z)]);
                }
                for (p[axis] = 0; p[axis] < length; ++p[axis]) {
                    double value = 0.0;
                    for (int i = -radius; i <= radius; ++i) {
                        const int q = p[axis] + i;
                        const int tap = i + radius;
                        if (q >= 0 && q < length) {
                            value += kernel[static_cast<std::size_t>(tap)] *
                                     line[static_cast<std::size_t>(q)];
                        }
                    }
                    voxels[out.index(p.x, p.y, p.z)] = static_cast<float>(value);
                }
            }
        }
    }
    out.voxels<float>().assign(voxels);
    return out;
}

// The 0/1 mask of a ball (voxel centres within `radius` of `centre`),
// blurred with σ in µm: the pipeline's input for a round organelle.
inline Volume blurredBall(glm::ivec3 dims, glm::vec3 voxelSize, glm::vec3 centre, float radius,
                          float sigmaUm) {
    const Volume mask = sampledVolume(dims, voxelSize, glm::vec3(0.0f), [&](glm::vec3 p) {
        return glm::length(p - centre) <= radius ? 1.0 : 0.0;
    });
    return gaussianBlurred(mask, sigmaUm);
}

} // namespace marion::test
