#include "MeshAdjacency.h"

#include <marion/processing/MeshMeasures.h>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include <algorithm>
#include <cmath>
#include <span>
#include <vector>

namespace marion {
namespace {

// Unit vector along `v`, or zero when `v` is zero. Scaling by the largest
// component first keeps tiny (sub-normal squared) lengths from dividing by 0.
glm::dvec3 safeNormalize(glm::dvec3 v) noexcept {
    const double scale = std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)});
    if (!(scale > 0.0) || !std::isfinite(scale)) {
        return glm::dvec3(0.0);
    }
    v /= scale;
    return v / glm::length(v);
}

// Six times the signed volume of the tetrahedron of triangle abc and the
// origin the corners are relative to (positive for a counter-clockwise
// triangle seen from outside); summed over a closed surface, its volume x 6.
double sixTimesSignedVolume(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
    return glm::dot(a, glm::cross(b, c));
}

glm::dvec3 centroidOf(const Mesh& mesh) {
    glm::dvec3 sum(0.0);
    mesh.positions.forEachBlock([&sum](std::span<const glm::vec3> block, std::size_t) {
        for (const glm::vec3& p : block) {
            sum += glm::dvec3(p);
        }
    });
    return mesh.positions.empty() ? sum : sum / static_cast<double>(mesh.positions.size());
}

} // namespace

MeshMeasures measureMesh(const Mesh& mesh) {
    detail::checkMeshInput(mesh, "measureMesh");
    MeshMeasures measures;
    // Relative to the box centre, the volume's signed tetrahedra stay small
    // and do not cancel in rounding for meshes far from the origin.
    const glm::dvec3 reference(mesh.bounds().centre());
    double area = 0.0;
    double volume = 0.0;
    for (std::size_t f = 0; f < mesh.triangleCount(); ++f) {
        const std::uint32_t ia = mesh.indices[3 * f];
        const std::uint32_t ib = mesh.indices[3 * f + 1];
        const std::uint32_t ic = mesh.indices[3 * f + 2];
        const glm::dvec3 a = glm::dvec3(mesh.positions[ia]) - reference;
        const glm::dvec3 b = glm::dvec3(mesh.positions[ib]) - reference;
        const glm::dvec3 c = glm::dvec3(mesh.positions[ic]) - reference;
        const double twiceArea = glm::length(glm::cross(b - a, c - a));
        area += 0.5 * twiceArea;
        volume += sixTimesSignedVolume(a, b, c) / 6.0;
        const double longest =
            std::max({glm::dot(b - a, b - a), glm::dot(c - b, c - b), glm::dot(a - c, a - c)});
        // A triangle whose height is below 1e-12 of its longest side is a
        // sliver at the limit of float positions: count it as degenerate.
        if (ia == ib || ib == ic || ic == ia || twiceArea <= 1e-12 * longest) {
            ++measures.degenerateTriangles;
        }
    }
    measures.areaUm2 = area;
    measures.volumeUm3 = volume;

    const detail::VertexFaces faces = detail::buildVertexFaces(mesh);
    const detail::VertexNeighbours neighbours = detail::buildVertexNeighbours(mesh, faces);
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        for (std::size_t n = neighbours.begin(v); n < neighbours.end(v); ++n) {
            if (neighbours.vertices[n] <= v) {
                continue; // each edge once, from its lower vertex
            }
            if (neighbours.faceCounts[n] == 1) {
                ++measures.boundaryEdges;
            } else if (neighbours.faceCounts[n] > 2) {
                ++measures.nonManifoldEdges;
            }
        }
    }
    measures.watertight = measures.boundaryEdges == 0 && measures.nonManifoldEdges == 0;
    return measures;
}

MeshWinding closedWinding(const Mesh& mesh) {
    detail::checkMeshInput(mesh, "closedWinding");
    const std::size_t faceCount = mesh.triangleCount();
    if (faceCount == 0) {
        return MeshWinding::Unknown;
    }
    for (std::size_t i = 0; i < 3 * faceCount; i += 3) {
        const std::uint32_t a = mesh.indices[i];
        const std::uint32_t b = mesh.indices[i + 1];
        const std::uint32_t c = mesh.indices[i + 2];
        if (a == b || b == c || c == a) {
            return MeshWinding::Unknown; // a degenerate triangle
        }
    }
    // Every directed edge once: a repeat means two triangles run along it
    // the same way (inconsistent winding or a non-manifold edge), and a
    // missing reverse an open boundary. The edges out of vertex v are those
    // to the vertex after v in each face around it.
    const detail::VertexFaces faces = detail::buildVertexFaces(mesh);
    const auto after = [&mesh](std::uint32_t face, std::uint32_t v) {
        const std::size_t first = 3 * static_cast<std::size_t>(face);
        const std::size_t k = mesh.indices[first] == v ? 0 : mesh.indices[first + 1] == v ? 1 : 2;
        return mesh.indices[first + (k + 1) % 3];
    };
    const auto edgesFrom = [&](std::uint32_t from, std::uint32_t to) {
        return std::ranges::count_if(faces.of(from),
                                     [&](std::uint32_t f) { return after(f, from) == to; });
    };
    const std::size_t vertexCount = mesh.vertexCount();
    for (std::uint32_t from = 0; from < vertexCount; ++from) {
        for (const std::uint32_t face : faces.of(from)) {
            const std::uint32_t to = after(face, from);
            if (edgesFrom(from, to) != 1 || edgesFrom(to, from) != 1) {
                return MeshWinding::Unknown;
            }
        }
    }

    // Pieces: vertices joined by triangles (union-find, halving).
    std::vector<std::uint32_t> parent(vertexCount);
    for (std::size_t v = 0; v < parent.size(); ++v) {
        parent[v] = static_cast<std::uint32_t>(v);
    }
    const auto root = [&parent](std::uint32_t v) {
        while (parent[v] != v) {
            parent[v] = parent[parent[v]];
            v = parent[v];
        }
        return v;
    };
    for (std::size_t f = 0; f < faceCount; ++f) {
        const std::uint32_t a = root(mesh.indices[3 * f]);
        parent[root(mesh.indices[3 * f + 1])] = a;
        parent[root(mesh.indices[3 * f + 2])] = a;
    }
    // Signed volume per piece, relative to the box centre (see measureMesh).
    const glm::dvec3 reference(mesh.bounds().centre());
    std::vector<double> volumes(vertexCount, 0.0);
    std::vector<bool> pieces(vertexCount, false); // roots of pieces with triangles
    for (std::size_t f = 0; f < faceCount; ++f) {
        const std::uint32_t ia = mesh.indices[3 * f];
        const glm::dvec3 a = glm::dvec3(mesh.positions[ia]) - reference;
        const glm::dvec3 b = glm::dvec3(mesh.positions[mesh.indices[3 * f + 1]]) - reference;
        const glm::dvec3 c = glm::dvec3(mesh.positions[mesh.indices[3 * f + 2]]) - reference;
        const std::uint32_t piece = root(ia);
        volumes[piece] += sixTimesSignedVolume(a, b, c);
        pieces[piece] = true;
    }
    bool positive = false;
    bool negative = false;
    for (std::size_t v = 0; v < parent.size(); ++v) {
        if (!pieces[v]) {
            continue; // not a root, or a vertex no triangle uses
        }
        if (volumes[v] > 0.0) {
            positive = true;
        } else if (volumes[v] < 0.0) {
            negative = true;
        } else {
            return MeshWinding::Unknown; // a closed piece with no volume: flat
        }
    }
    if (positive == negative) {
        return MeshWinding::Unknown;
    }
    return positive ? MeshWinding::Outward : MeshWinding::Inward;
}

void computeVertexNormals(Mesh& mesh) {
    detail::checkMeshInput(mesh, "computeVertexNormals");
    const std::size_t vertexCount = mesh.vertexCount();
    const std::size_t faceCount = mesh.triangleCount();
    // The cross product's length is twice the area, so summing it weights by
    // area. Single precision suffices for micrometre meshes; should huge
    // coordinates overflow it, the sums are redone in double.
    mesh.normals.clear();
    mesh.normals.resize(vertexCount, glm::vec3(0.0f));
    for (std::size_t f = 0; f < faceCount; ++f) {
        const std::uint32_t ia = mesh.indices[3 * f];
        const std::uint32_t ib = mesh.indices[3 * f + 1];
        const std::uint32_t ic = mesh.indices[3 * f + 2];
        const glm::vec3 a = mesh.positions[ia];
        const glm::vec3 n = glm::cross(mesh.positions[ib] - a, mesh.positions[ic] - a);
        mesh.normals[ia] += n;
        mesh.normals[ib] += n;
        mesh.normals[ic] += n;
    }
    bool overflow = false;
    mesh.normals.forEachBlock([&overflow](std::span<const glm::vec3> block, std::size_t) {
        for (const glm::vec3& n : block) {
            overflow =
                overflow || !std::isfinite(n.x) || !std::isfinite(n.y) || !std::isfinite(n.z);
        }
    });
    if (overflow) {
        std::vector<glm::dvec3> sums(vertexCount, glm::dvec3(0.0));
        for (std::size_t f = 0; f < faceCount; ++f) {
            const std::uint32_t ia = mesh.indices[3 * f];
            const std::uint32_t ib = mesh.indices[3 * f + 1];
            const std::uint32_t ic = mesh.indices[3 * f + 2];
            const glm::dvec3 a(mesh.positions[ia]);
            const glm::dvec3 n =
                glm::cross(glm::dvec3(mesh.positions[ib]) - a, glm::dvec3(mesh.positions[ic]) - a);
            sums[ia] += n;
            sums[ib] += n;
            sums[ic] += n;
        }
        for (std::size_t v = 0; v < vertexCount; ++v) {
            mesh.normals[v] = glm::vec3(safeNormalize(sums[v]));
        }
    } else {
        mesh.normals.forEachBlock([](std::span<glm::vec3> block, std::size_t) {
            for (glm::vec3& n : block) {
                n = glm::vec3(safeNormalize(glm::dvec3(n)));
            }
        });
    }

    std::vector<std::uint32_t> pending;
    for (std::size_t v = 0; v < vertexCount; ++v) {
        if (mesh.normals[v] == glm::vec3(0.0f)) {
            pending.push_back(static_cast<std::uint32_t>(v));
        }
    }
    if (pending.empty()) {
        return;
    }
    // Spread normals into areas without area (coincident vertices of an
    // iso-surface at a voxel value) from their neighbours, a ring per pass.
    const detail::VertexFaces faces = detail::buildVertexFaces(mesh);
    const detail::VertexNeighbours neighbours = detail::buildVertexNeighbours(mesh, faces);
    std::vector<std::pair<std::uint32_t, glm::vec3>> found;
    std::vector<std::uint32_t> still;
    while (!pending.empty()) {
        found.clear();
        still.clear();
        for (const std::uint32_t v : pending) {
            glm::dvec3 sum(0.0);
            for (std::size_t n = neighbours.begin(v); n < neighbours.end(v); ++n) {
                sum += glm::dvec3(mesh.normals[neighbours.vertices[n]]);
            }
            const glm::dvec3 unit = safeNormalize(sum);
            if (unit != glm::dvec3(0.0)) {
                found.emplace_back(v, glm::vec3(unit));
            } else {
                still.push_back(v);
            }
        }
        if (found.empty()) {
            break;
        }
        for (const auto& [v, unit] : found) {
            mesh.normals[v] = unit;
        }
        pending.swap(still);
    }
    if (!pending.empty()) {
        const glm::dvec3 centroid = centroidOf(mesh);
        for (const std::uint32_t v : pending) {
            const glm::dvec3 outward = safeNormalize(glm::dvec3(mesh.positions[v]) - centroid);
            mesh.normals[v] =
                glm::vec3(outward != glm::dvec3(0.0) ? outward : glm::dvec3(0.0, 0.0, 1.0));
        }
    }
}

} // namespace marion
