#include "SurfaceTestSupport.h"

#include <marion/core/Error.h>
#include <marion/processing/IsoSurface.h>
#include <marion/processing/MeshMeasures.h>
#include <marion/processing/MeshSmoothing.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <random>
#include <utility>
#include <vector>

namespace marion {
namespace {

constexpr float RADIUS = 2.0f;

// An icosphere whose vertices are moved along the radius by up to ±3 %,
// from a fixed seed (mt19937's output is specified; its distributions are not).
Mesh noisyBall() {
    Mesh mesh = makeIcosphere(5, RADIUS);
    std::mt19937 random(20240531u);
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        const double unit = static_cast<double>(random()) / 4294967295.0 * 2.0 - 1.0;
        mesh.positions[v] *= static_cast<float>(1.0 + 0.03 * unit);
    }
    return mesh;
}

// Mean distance of a vertex from the centroid of its neighbours (the
// umbrella Laplacian's length) relative to the radius: the high-frequency
// part of the surface, which smoothing removes while keeping the shape.
double roughness(const Mesh& mesh) {
    std::vector<glm::dvec3> sum(mesh.vertexCount(), glm::dvec3(0.0));
    std::vector<int> count(mesh.vertexCount(), 0);
    // Each neighbour is met twice on a closed surface (once per side of the
    // edge), which does not change the mean.
    for (std::size_t f = 0; f < mesh.triangleCount(); ++f) {
        for (std::size_t e = 0; e < 3; ++e) {
            const std::uint32_t a = mesh.indices[3 * f + e];
            const std::uint32_t b = mesh.indices[3 * f + (e + 1) % 3];
            sum[a] += glm::dvec3(mesh.positions[b]);
            sum[b] += glm::dvec3(mesh.positions[a]);
            ++count[a];
            ++count[b];
        }
    }
    double total = 0.0;
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        total +=
            glm::length(sum[v] / static_cast<double>(count[v]) - glm::dvec3(mesh.positions[v]));
    }
    return total / static_cast<double>(mesh.vertexCount()) / static_cast<double>(RADIUS);
}

double meanNormalCosine(const Mesh& mesh, glm::vec3 centre = glm::vec3(0.0f)) {
    double sum = 0.0;
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        sum += static_cast<double>(
            glm::dot(mesh.normals[v], glm::normalize(mesh.positions[v] - centre)));
    }
    return sum / static_cast<double>(mesh.vertexCount());
}

TEST(MeshSmoothingTest, TaubinReducesRoughnessAndKeepsTheVolumeOfANoisyBall) {
    Mesh mesh = noisyBall();
    const double roughBefore = roughness(mesh);
    const double volumeBefore = measureMesh(mesh).volumeUm3;
    const auto indicesBefore = mesh.indices;
    taubinSmooth(mesh, 10);
    const double roughAfter = roughness(mesh);
    const double volumeAfter = measureMesh(mesh).volumeUm3;
    // A clean icosphere of this level measures 0.0011 (its own curvature).
    EXPECT_LT(roughAfter, roughBefore / 5.0) << roughBefore << " -> " << roughAfter;
    // Bound: the volume changes by less than 1 %.
    EXPECT_NEAR(volumeAfter / volumeBefore, 1.0, 0.01);
    EXPECT_EQ(mesh.indices, indicesBefore) << "smoothing moves vertices only";
    EXPECT_TRUE(test::finiteWithUnitNormals(mesh));
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        EXPECT_GT(glm::dot(mesh.normals[v], glm::normalize(mesh.positions[v])), 0.8f);
    }
    EXPECT_GT(meanNormalCosine(mesh), 0.98);
}

TEST(MeshSmoothingTest, TaubinShrinksFarLessThanLaplacianSmoothing) {
    // λ = μ = 0.5 makes every step a plain Laplacian step: the ball shrinks.
    Mesh taubin = noisyBall();
    Mesh laplacian = noisyBall();
    const double before = measureMesh(taubin).volumeUm3;
    taubinSmooth(taubin, 20);
    taubinSmooth(laplacian, 20, 0.5f, 0.5f);
    const double taubinLoss = 1.0 - measureMesh(taubin).volumeUm3 / before;
    const double laplacianLoss = 1.0 - measureMesh(laplacian).volumeUm3 / before;
    EXPECT_GT(laplacianLoss, 0.02);
    EXPECT_LT(std::abs(taubinLoss), laplacianLoss / 5.0)
        << "taubin " << taubinLoss << ", laplacian " << laplacianLoss;
}

TEST(MeshSmoothingTest, TaubinSmoothsTheVoxelRipplesOfAnIsoSurface) {
    // A ball's mask at 0.1 µm, barely blurred: the surface keeps the grid's
    // ripples, which smoothing removes without moving the surface in or out.
    const glm::vec3 voxel(0.1f);
    const glm::ivec3 dims(48, 48, 48);
    const glm::vec3 centre = glm::vec3(dims) * voxel * 0.5f + glm::vec3(0.031f);
    Mesh mesh = extractIsoSurface(test::blurredBall(dims, voxel, centre, RADIUS, 0.05f), 0.5f);
    const double roughBefore = roughness(mesh);
    const double cosineBefore = meanNormalCosine(mesh, centre);
    const double volumeBefore = measureMesh(mesh).volumeUm3;
    taubinSmooth(mesh, 10);
    EXPECT_LT(roughness(mesh), roughBefore / 2.0);
    EXPECT_GT(meanNormalCosine(mesh, centre), cosineBefore);
    EXPECT_NEAR(measureMesh(mesh).volumeUm3 / volumeBefore, 1.0, 0.01);
    EXPECT_TRUE(measureMesh(mesh).watertight);
    EXPECT_TRUE(test::finiteWithUnitNormals(mesh));
}

TEST(MeshSmoothingTest, BoundaryVerticesStayPut) {
    // A hemisphere-like open patch: the icosphere's upper half.
    const Mesh sphere = noisyBall();
    Mesh open;
    open.positions = sphere.positions;
    for (std::size_t f = 0; f < sphere.triangleCount(); ++f) {
        if (test::faceCentre(sphere, f).z > 0.0) {
            for (std::size_t c = 0; c < 3; ++c) {
                open.indices.push_back(sphere.indices[3 * f + c]);
            }
        }
    }
    const MeshMeasures before = measureMesh(open);
    ASSERT_GT(before.boundaryEdges, 0u);
    Mesh smoothed = open;
    taubinSmooth(smoothed, 5);
    std::size_t fixed = 0;
    std::size_t moved = 0;
    std::vector<bool> onBoundary(open.vertexCount(), false);
    {
        std::map<std::pair<std::uint32_t, std::uint32_t>, int> edges;
        for (std::size_t f = 0; f < open.triangleCount(); ++f) {
            for (std::size_t e = 0; e < 3; ++e) {
                const std::uint32_t a = open.indices[3 * f + e];
                const std::uint32_t b = open.indices[3 * f + (e + 1) % 3];
                ++edges[{std::min(a, b), std::max(a, b)}];
            }
        }
        for (const auto& [edge, count] : edges) {
            if (count == 1) {
                onBoundary[edge.first] = true;
                onBoundary[edge.second] = true;
            }
        }
    }
    for (std::size_t v = 0; v < open.vertexCount(); ++v) {
        if (onBoundary[v]) {
            EXPECT_EQ(smoothed.positions[v], open.positions[v]) << "vertex " << v;
            ++fixed;
        } else if (smoothed.positions[v] != open.positions[v]) {
            ++moved;
        }
    }
    EXPECT_GT(fixed, 0u);
    EXPECT_GT(moved, open.vertexCount() / 3);
    EXPECT_EQ(measureMesh(smoothed).boundaryEdges, before.boundaryEdges);
    EXPECT_TRUE(test::finiteWithUnitNormals(smoothed));
}

TEST(MeshSmoothingTest, ZeroIterationsLeaveTheMeshAsItIs) {
    const Mesh original = noisyBall();
    Mesh mesh = original;
    taubinSmooth(mesh, 0);
    EXPECT_EQ(mesh.positions, original.positions);
    EXPECT_EQ(mesh.normals, original.normals);
    Mesh empty;
    EXPECT_NO_THROW(taubinSmooth(empty, 3));
    EXPECT_EQ(empty.vertexCount(), 0u);
}

TEST(MeshSmoothingTest, BadParametersAndBrokenMeshesAreRejected) {
    Mesh mesh = makeIcosphere(1);
    const Mesh original = mesh;
    EXPECT_THROW(taubinSmooth(mesh, -1), ConfigError);
    EXPECT_THROW(taubinSmooth(mesh, 2, std::numeric_limits<float>::quiet_NaN()), ConfigError);
    EXPECT_THROW(taubinSmooth(mesh, 2, 0.5f, std::numeric_limits<float>::infinity()), ConfigError);
    // Factors that make the filter amplify instead of damp diverge: refused,
    // and the mesh is left as it was.
    EXPECT_THROW(taubinSmooth(mesh, 500, 30.0f, -30.0f), ConfigError);
    EXPECT_EQ(mesh.positions, original.positions);
    mesh.indices[5] = 1000;
    EXPECT_THROW(taubinSmooth(mesh, 2), DataError);
}

} // namespace
} // namespace marion
