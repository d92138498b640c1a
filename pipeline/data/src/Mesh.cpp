#include <marion/core/Assert.h>
#include <marion/core/Error.h>
#include <marion/data/Mesh.h>

#include <glm/geometric.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <unordered_map>

namespace marion {

float Bounds::radius() const noexcept {
    return glm::length(max - min) * 0.5f;
}

glm::vec3 solidCentroid(const Mesh& surface) noexcept {
    glm::dvec3 sum(0.0);
    double volume = 0.0;
    for (std::size_t t = 0; t + 2 < surface.indices.size(); t += 3) {
        const glm::dvec3 a(surface.positions[surface.indices[t]]);
        const glm::dvec3 b(surface.positions[surface.indices[t + 1]]);
        const glm::dvec3 c(surface.positions[surface.indices[t + 2]]);
        const double v = glm::dot(a, glm::cross(b, c)) / 6.0;
        volume += v;
        sum += v * (a + b + c) / 4.0;
    }
    if (std::abs(volume) > 1e-12) {
        const glm::dvec3 centre = sum / volume;
        if (std::isfinite(centre.x) && std::isfinite(centre.y) && std::isfinite(centre.z)) {
            return glm::vec3(centre);
        }
    }
    glm::dvec3 mean(0.0);
    for (std::size_t v = 0; v < surface.vertexCount(); ++v) {
        mean += glm::dvec3(surface.positions[v]);
    }
    return surface.vertexCount() > 0 ? glm::vec3(mean / double(surface.vertexCount()))
                                     : glm::vec3(0.0f);
}

Bounds Mesh::bounds() const noexcept {
    return boundsOf(positions);
}

Bounds boundsOf(const PagedArray<glm::vec3>& points) noexcept {
    if (points.empty()) {
        return {};
    }
    Bounds box{points[0], points[0]};
    points.forEachBlock([&box](std::span<const glm::vec3> block, std::size_t) {
        for (const glm::vec3& p : block) {
            box.min = glm::min(box.min, p);
            box.max = glm::max(box.max, p);
        }
    });
    return box;
}

void Mesh::validate() const {
    if (indices.size() % 3 != 0) {
        throw DataError("mesh has " + std::to_string(indices.size()) +
                        " indices, which is not a whole number of triangles");
    }
    if (!normals.empty() && normals.size() != positions.size()) {
        throw DataError("mesh has " + std::to_string(normals.size()) + " normals for " +
                        std::to_string(positions.size()) + " positions");
    }
    for (std::size_t i = 0; i < indices.size(); ++i) {
        if (indices[i] >= positions.size()) {
            throw DataError("mesh index " + std::to_string(i) + " is " +
                            std::to_string(indices[i]) + " but there are only " +
                            std::to_string(positions.size()) + " vertices");
        }
    }
    const auto finite = [](const glm::vec3& v) {
        return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
    };
    for (std::size_t i = 0; i < positions.size(); ++i) {
        if (!finite(positions[i]) || (!normals.empty() && !finite(normals[i]))) {
            throw DataError("mesh vertex " + std::to_string(i) + " has a non-finite coordinate");
        }
    }
}

Mesh makeIcosphere(int subdivisions, float radius) {
    MARION_ASSERT(subdivisions >= 0 && subdivisions <= 8,
                  "makeIcosphere(): subdivisions must be 0..8");
    // The 12 vertices of an icosahedron: cyclic permutations of (0, ±1, ±φ).
    const float phi = (1.0f + std::sqrt(5.0f)) * 0.5f;
    std::vector<glm::vec3> unit = {
        {-1, phi, 0},  {1, phi, 0},  {-1, -phi, 0}, {1, -phi, 0}, {0, -1, phi},  {0, 1, phi},
        {0, -1, -phi}, {0, 1, -phi}, {phi, 0, -1},  {phi, 0, 1},  {-phi, 0, -1}, {-phi, 0, 1},
    };
    for (glm::vec3& v : unit) {
        v = glm::normalize(v);
    }
    std::vector<std::uint32_t> faces = {
        0, 11, 5,  0, 5,  1, 0, 1, 7, 0, 7,  10, 0, 10, 11, 1, 5, 9, 5, 11,
        4, 11, 10, 2, 10, 7, 6, 7, 1, 8, 3,  9,  4, 3,  4,  2, 3, 2, 6, 3,
        6, 8,  3,  8, 9,  4, 9, 5, 2, 4, 11, 6,  2, 10, 8,  6, 7, 9, 8, 1,
    };
    for (int level = 0; level < subdivisions; ++level) {
        std::unordered_map<std::uint64_t, std::uint32_t> midpoints;
        const auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
            const std::uint64_t key = (std::uint64_t{std::min(a, b)} << 32) | std::max(a, b);
            const auto [it, inserted] = midpoints.try_emplace(key, 0u);
            if (inserted) {
                it->second = static_cast<std::uint32_t>(unit.size());
                unit.push_back(glm::normalize(unit[a] + unit[b]));
            }
            return it->second;
        };
        std::vector<std::uint32_t> next;
        next.reserve(faces.size() * 4);
        for (std::size_t f = 0; f < faces.size(); f += 3) {
            const std::uint32_t a = faces[f];
            const std::uint32_t b = faces[f + 1];
            const std::uint32_t c = faces[f + 2];
            const std::uint32_t ab = midpoint(a, b);
            const std::uint32_t bc = midpoint(b, c);
            const std::uint32_t ca = midpoint(c, a);
            next.insert(next.end(), {a, ab, ca, b, bc, ab, c, ca, bc, ab, bc, ca});
        }
        faces = std::move(next);
    }
    Mesh mesh;
    mesh.normals.assign(unit);
    for (const glm::vec3& v : unit) {
        mesh.positions.push_back(v * radius);
    }
    mesh.indices.assign(faces);
    return mesh;
}

double icosphereChordError(int subdivisions) {
    MARION_ASSERT(subdivisions >= 0 && subdivisions <= 8,
                  "icosphereChordError(): subdivisions must be 0..8");
    const Mesh mesh = makeIcosphere(subdivisions, 1.0f);
    // Every triangle is acute, so the point of its plane nearest the centre
    // (the circumcentre) lies inside it: the gap there is 1 - plane distance.
    double worst = 0.0;
    for (std::size_t f = 0; f < mesh.indices.size(); f += 3) {
        const glm::dvec3 a = mesh.positions[mesh.indices[f]];
        const glm::dvec3 b = mesh.positions[mesh.indices[f + 1]];
        const glm::dvec3 c = mesh.positions[mesh.indices[f + 2]];
        const double distance = std::abs(glm::dot(glm::normalize(glm::cross(b - a, c - a)), a));
        worst = std::max(worst, 1.0 - distance);
    }
    return worst;
}

int icosphereSubdivisionsFor(double maxRelativeError) noexcept {
    // icosphereChordError(0..8), printed once; MeshTest checks the table
    // against the meshes, so it cannot drift from makeIcosphere.
    constexpr double CHORD_ERROR[] = {2.053455545e-01, 6.582770039e-02, 1.775305143e-02,
                                      4.528406697e-03, 1.137906688e-03, 2.848179310e-04,
                                      7.128676944e-05, 1.783206941e-05, 4.491313745e-06};
    for (int level = 0; level <= 8; ++level) {
        if (CHORD_ERROR[level] <= maxRelativeError) {
            return level;
        }
    }
    return 8;
}

} // namespace marion
