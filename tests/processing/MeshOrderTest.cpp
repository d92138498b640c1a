#include "SurfaceTestSupport.h"

#include <marion/core/Error.h>
#include <marion/processing/IsoSurface.h>
#include <marion/processing/MeshMeasures.h>
#include <marion/processing/MeshOrder.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <deque>
#include <tuple>
#include <vector>

namespace marion {
namespace {

// Vertices transformed per triangle with a FIFO post-transform cache of 16
// entries, counted here independently of meshoptimizer.
double fifoAcmr(const Mesh& mesh) {
    std::deque<std::uint32_t> cache;
    std::size_t misses = 0;
    for (const std::uint32_t v : mesh.indices) {
        if (std::find(cache.begin(), cache.end(), v) == cache.end()) {
            ++misses;
            cache.push_front(v);
            if (cache.size() > 16) {
                cache.pop_back();
            }
        }
    }
    return double(misses) / double(mesh.triangleCount());
}

using Corner = std::tuple<float, float, float>;
using Triangle = std::array<Corner, 3>;

// Each triangle as its corner positions, rotated to start at the smallest
// corner (so the winding is kept), all sorted: equal for the same surface.
std::vector<Triangle> trianglesOf(const Mesh& mesh) {
    std::vector<Triangle> out;
    for (std::size_t f = 0; f < mesh.triangleCount(); ++f) {
        Triangle t{};
        for (std::size_t c = 0; c < 3; ++c) {
            const glm::vec3 p = mesh.positions[mesh.indices[3 * f + c]];
            t[c] = {p.x, p.y, p.z};
        }
        std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
        out.push_back(t);
    }
    std::sort(out.begin(), out.end());
    return out;
}

// Every vertex as (position, normal), sorted.
std::vector<std::array<float, 6>> verticesOf(const Mesh& mesh) {
    std::vector<std::array<float, 6>> out;
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        const glm::vec3 p = mesh.positions[v];
        const glm::vec3 n = mesh.normals[v];
        out.push_back({p.x, p.y, p.z, n.x, n.y, n.z});
    }
    std::sort(out.begin(), out.end());
    return out;
}

TEST(MeshOrderTest, SameTrianglesAndWindingWithFewerVertexCacheMisses) {
    const glm::ivec3 dims(40, 40, 40);
    const glm::vec3 voxel(0.1f);
    Mesh ball =
        extractIsoSurface(test::blurredBall(dims, voxel, glm::vec3(2.0f), 1.5f, 0.15f), 0.5f);
    computeVertexNormals(ball);
    ASSERT_GT(ball.triangleCount(), 10000u);
    Mesh ordered = ball;
    optimizeVertexOrder(ordered);

    EXPECT_EQ(ordered.vertexCount(), ball.vertexCount());
    EXPECT_EQ(trianglesOf(ordered), trianglesOf(ball)) << "the same triangles, the same winding";
    EXPECT_EQ(verticesOf(ordered), verticesOf(ball)) << "normals move with their positions";
    EXPECT_EQ(closedWinding(ordered), MeshWinding::Outward);
    // Marching tetrahedra's order revisits each vertex a slab later, long
    // after a 16-entry cache has lost it; a cache order keeps it.
    const double before = fifoAcmr(ball);
    const double after = fifoAcmr(ordered);
    EXPECT_LT(after, 0.8 * before);
    EXPECT_LT(after, 0.75);
    // Vertices are numbered in order of first use.
    std::uint32_t next = 0;
    for (const std::uint32_t v : ordered.indices) {
        ASSERT_LE(v, next);
        next = std::max(next, v + 1);
    }
}

TEST(MeshOrderTest, UnusedVerticesGoLastAndAnEmptyMeshStaysEmpty) {
    Mesh mesh;
    mesh.positions.assign({{9, 9, 9}, {0, 0, 0}, {1, 0, 0}, {8, 8, 8}, {0, 1, 0}});
    mesh.indices.assign({1, 2, 4});
    optimizeVertexOrder(mesh);
    ASSERT_EQ(mesh.vertexCount(), 5u);
    EXPECT_TRUE(mesh.normals.empty());
    EXPECT_EQ(mesh.positions[0], glm::vec3(0, 0, 0));
    EXPECT_EQ(mesh.positions[1], glm::vec3(1, 0, 0));
    EXPECT_EQ(mesh.positions[2], glm::vec3(0, 1, 0));
    EXPECT_EQ(mesh.positions[3], glm::vec3(9, 9, 9));
    EXPECT_EQ(mesh.positions[4], glm::vec3(8, 8, 8));
    EXPECT_EQ(mesh.indices, (PagedArray<std::uint32_t>{0, 1, 2}));

    Mesh empty;
    empty.positions.assign({{1, 2, 3}});
    optimizeVertexOrder(empty);
    ASSERT_EQ(empty.vertexCount(), 1u);
    EXPECT_EQ(empty.positions[0], glm::vec3(1, 2, 3));
}

TEST(MeshOrderTest, BrokenMeshesAreRejected) {
    Mesh outOfRange = makeIcosphere(1);
    outOfRange.indices[4] = static_cast<std::uint32_t>(outOfRange.vertexCount());
    EXPECT_THROW(optimizeVertexOrder(outOfRange), DataError);
    Mesh normals = makeIcosphere(1);
    normals.normals.resize(3);
    EXPECT_THROW(optimizeVertexOrder(normals), DataError);
}

} // namespace
} // namespace marion
