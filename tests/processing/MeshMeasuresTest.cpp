#include "SurfaceTestSupport.h"

#include <marion/core/Error.h>
#include <marion/processing/MeshMeasures.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <string>

namespace marion {
namespace {

// The unit cube [0,1]^3 + offset, 12 triangles counter-clockwise from outside.
Mesh unitCube(glm::vec3 offset = glm::vec3(0.0f)) {
    Mesh mesh;
    for (int i = 0; i < 8; ++i) {
        mesh.positions.push_back(offset + glm::vec3(i & 1, (i >> 1) & 1, (i >> 2) & 1));
    }
    mesh.indices.assign({
        0, 2, 1, 1, 2, 3, // z = 0, seen from -z
        4, 5, 6, 5, 7, 6, // z = 1
        0, 1, 4, 1, 5, 4, // y = 0
        2, 6, 3, 3, 6, 7, // y = 1
        0, 4, 2, 2, 4, 6, // x = 0
        1, 3, 5, 3, 7, 5, // x = 1
    });
    return mesh;
}

TEST(MeshMeasuresTest, UnitCubeHasAreaSixVolumeOneAndIsWatertight) {
    const MeshMeasures measures = measureMesh(unitCube());
    EXPECT_DOUBLE_EQ(measures.areaUm2, 6.0);
    EXPECT_DOUBLE_EQ(measures.volumeUm3, 1.0);
    EXPECT_EQ(measures.boundaryEdges, 0u);
    EXPECT_EQ(measures.nonManifoldEdges, 0u);
    EXPECT_EQ(measures.degenerateTriangles, 0u);
    EXPECT_TRUE(measures.watertight);
    EXPECT_TRUE(test::topologyOf(unitCube()).closedAndConsistent);
}

TEST(MeshMeasuresTest, VolumeIsExactFarFromTheOriginAndNegativeWhenInverted) {
    EXPECT_DOUBLE_EQ(measureMesh(unitCube({1000.0f, -2000.0f, 4096.0f})).volumeUm3, 1.0);
    Mesh inverted = unitCube();
    for (std::size_t f = 0; f < inverted.triangleCount(); ++f) {
        std::swap(inverted.indices[3 * f + 1], inverted.indices[3 * f + 2]);
    }
    EXPECT_DOUBLE_EQ(measureMesh(inverted).volumeUm3, -1.0);
    EXPECT_DOUBLE_EQ(measureMesh(inverted).areaUm2, 6.0);
}

TEST(MeshMeasuresTest, OpenMeshCountsItsBoundaryEdges) {
    Mesh open = unitCube();
    open.indices.resize(open.indices.size() - 6); // drop the x = 1 face: a square hole
    const MeshMeasures measures = measureMesh(open);
    EXPECT_EQ(measures.boundaryEdges, 4u);
    EXPECT_EQ(measures.nonManifoldEdges, 0u);
    EXPECT_FALSE(measures.watertight);
    EXPECT_DOUBLE_EQ(measures.areaUm2, 5.0);

    Mesh triangle;
    triangle.positions.assign({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
    triangle.indices.assign({0, 1, 2});
    EXPECT_EQ(measureMesh(triangle).boundaryEdges, 3u);
    EXPECT_DOUBLE_EQ(measureMesh(triangle).areaUm2, 0.5);
}

TEST(MeshMeasuresTest, ThreeTrianglesOnOneEdgeAreNonManifold) {
    Mesh fin;
    fin.positions.assign({{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, -1, 0}});
    fin.indices.assign({0, 1, 2, 1, 0, 3, 0, 1, 4});
    const MeshMeasures measures = measureMesh(fin);
    EXPECT_EQ(measures.nonManifoldEdges, 1u);
    EXPECT_EQ(measures.boundaryEdges, 6u);
    EXPECT_FALSE(measures.watertight);
}

TEST(MeshMeasuresTest, DegenerateTrianglesAreCounted) {
    Mesh mesh = unitCube();
    mesh.positions.push_back({0.5f, 0.5f, 0.5f});
    mesh.indices.append(std::vector<std::uint32_t>{0, 0, 1}); // repeated index
    mesh.indices.append(std::vector<std::uint32_t>{0, 7, 8}); // collinear: the main diagonal
    const MeshMeasures measures = measureMesh(mesh);
    EXPECT_EQ(measures.degenerateTriangles, 2u);
    EXPECT_NEAR(measures.areaUm2, 6.0, 1e-6);
}

TEST(MeshMeasuresTest, EmptyMeshMeasuresZeroAndCountsAsClosed) {
    const MeshMeasures measures = measureMesh(Mesh{});
    EXPECT_EQ(measures.areaUm2, 0.0);
    EXPECT_EQ(measures.volumeUm3, 0.0);
    EXPECT_TRUE(measures.watertight);
}

TEST(MeshMeasuresTest, IcosphereMeasuresApproachTheSphere) {
    const Mesh sphere = makeIcosphere(6, 2.0f);
    const MeshMeasures measures = measureMesh(sphere);
    EXPECT_NEAR(measures.areaUm2 / (16.0 * std::numbers::pi), 1.0, 1e-3);
    EXPECT_NEAR(measures.volumeUm3 / (32.0 / 3.0 * std::numbers::pi), 1.0, 1e-3);
    EXPECT_TRUE(measures.watertight);
}

TEST(MeshMeasuresTest, BrokenMeshesAreRejectedWithTheirDefect) {
    Mesh outOfRange = unitCube();
    outOfRange.indices[7] = 8;
    try {
        (void)measureMesh(outOfRange);
        FAIL() << "an index out of range was accepted";
    } catch (const DataError& error) {
        const std::string message = error.what();
        EXPECT_NE(message.find("measureMesh"), std::string::npos) << message;
        EXPECT_NE(message.find("triangle 2"), std::string::npos) << message;
    }
    Mesh notFinite = unitCube();
    notFinite.positions[3].y = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW((void)measureMesh(notFinite), DataError);
    EXPECT_THROW(computeVertexNormals(notFinite), DataError);
    Mesh partial = unitCube();
    partial.indices.push_back(0);
    EXPECT_THROW((void)measureMesh(partial), DataError);
    EXPECT_THROW(computeVertexNormals(outOfRange), DataError);
}

TEST(MeshMeasuresTest, VertexNormalsOfAnIcosphereAreRadial) {
    Mesh sphere = makeIcosphere(4, 3.0f);
    sphere.normals.clear();
    computeVertexNormals(sphere);
    ASSERT_TRUE(test::finiteWithUnitNormals(sphere));
    for (std::size_t v = 0; v < sphere.vertexCount(); ++v) {
        EXPECT_GT(glm::dot(sphere.normals[v], glm::normalize(sphere.positions[v])), 0.9999f);
    }
}

TEST(MeshMeasuresTest, VertexNormalsOfTheCubeAreWeightedByArea) {
    Mesh cube = unitCube();
    computeVertexNormals(cube);
    // Corner 1 has two triangles (of area 1/2) on each of the faces z = 0
    // and y = 0 but one on x = 1; corner 0 one on each of its faces.
    EXPECT_NEAR(glm::dot(cube.normals[1], glm::normalize(glm::vec3(0.5f, -1.0f, -1.0f))), 1.0f,
                1e-6f);
    EXPECT_NEAR(glm::dot(cube.normals[0], glm::normalize(glm::vec3(-1.0f))), 1.0f, 1e-6f);
}

TEST(MeshMeasuresTest, VertexNormalsStayFiniteWithoutArea) {
    // A quad of two triangles, a zero-area triangle hanging off it on a
    // vertex of its own, an isolated vertex, and a separate all-coincident
    // triangle: every normal finite and unit.
    Mesh mesh;
    mesh.positions.assign({{0, 0, 0},
                           {1, 0, 0},
                           {1, 1, 0},
                           {0, 1, 0},
                           {1, 1, 0},
                           {7, 7, 7},
                           {5, 5, 5},
                           {5, 5, 5},
                           {5, 5, 5}});
    mesh.indices.assign({0, 1, 2, 0, 2, 3, 2, 4, 2, 6, 7, 8});
    computeVertexNormals(mesh);
    ASSERT_TRUE(test::finiteWithUnitNormals(mesh));
    EXPECT_NEAR(mesh.normals[0].z, 1.0f, 1e-6f);
    // Vertex 4 has no area around it: it takes its neighbour's normal.
    EXPECT_NEAR(mesh.normals[4].z, 1.0f, 1e-6f);
}

// `second` appended to `first`, its indices shifted past first's vertices.
Mesh joined(Mesh first, const Mesh& second) {
    const auto offset = static_cast<std::uint32_t>(first.positions.size());
    for (std::size_t v = 0; v < second.positions.size(); ++v) {
        first.positions.push_back(second.positions[v]);
    }
    for (std::size_t i = 0; i < second.indices.size(); ++i) {
        first.indices.push_back(second.indices[i] + offset);
    }
    return first;
}

Mesh inverted(Mesh mesh) {
    for (std::size_t f = 0; f < mesh.triangleCount(); ++f) {
        std::swap(mesh.indices[3 * f + 1], mesh.indices[3 * f + 2]);
    }
    return mesh;
}

TEST(MeshMeasuresTest, ClosedWindingOfClosedConsistentMeshes) {
    EXPECT_EQ(closedWinding(unitCube()), MeshWinding::Outward);
    EXPECT_EQ(closedWinding(inverted(unitCube())), MeshWinding::Inward);
    EXPECT_EQ(closedWinding(makeIcosphere(4, 3.0f)), MeshWinding::Outward);
    // Far from the origin the per-piece volumes still have their sign.
    EXPECT_EQ(closedWinding(unitCube({1.0e5f, -2.0e5f, 4.0e5f})), MeshWinding::Outward);
    // Two separate bodies, both outward; an unused vertex changes nothing.
    Mesh two = joined(unitCube(), unitCube({3.0f, 0.0f, 0.0f}));
    two.positions.push_back({9.0f, 9.0f, 9.0f});
    EXPECT_EQ(closedWinding(two), MeshWinding::Outward);
    EXPECT_EQ(closedWinding(inverted(two)), MeshWinding::Inward);
}

TEST(MeshMeasuresTest, ClosedWindingIsUnknownUnlessCertain) {
    EXPECT_EQ(closedWinding(Mesh{}), MeshWinding::Unknown);
    Mesh open = unitCube();
    open.indices.resize(open.indices.size() - 6);
    EXPECT_EQ(closedWinding(open), MeshWinding::Unknown);
    // One triangle wound the other way: every edge still has two triangles.
    Mesh flipped = unitCube();
    std::swap(flipped.indices[1], flipped.indices[2]);
    EXPECT_TRUE(measureMesh(flipped).watertight);
    EXPECT_EQ(closedWinding(flipped), MeshWinding::Unknown);
    // One body outward, one inward: culling either side would be wrong.
    EXPECT_EQ(closedWinding(joined(unitCube(), inverted(unitCube({3.0f, 0.0f, 0.0f})))),
              MeshWinding::Unknown);
    // A hollow shell: its cavity is wound inward, so from inside the cavity
    // the nearest face is a back face.
    Mesh cavity = makeIcosphere(2, 1.0f);
    Mesh shell = joined(makeIcosphere(2, 2.0f), inverted(cavity));
    EXPECT_EQ(closedWinding(shell), MeshWinding::Unknown);
    // A degenerate triangle, and a closed piece with no volume (a flat
    // double-sided square).
    Mesh degenerate = unitCube();
    degenerate.indices.append(std::vector<std::uint32_t>{0, 0, 1});
    EXPECT_EQ(closedWinding(degenerate), MeshWinding::Unknown);
    Mesh flat;
    flat.positions.assign({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}});
    flat.indices.assign({0, 1, 2, 0, 2, 3, 0, 2, 1, 0, 3, 2});
    EXPECT_EQ(closedWinding(flat), MeshWinding::Unknown);
}

TEST(MeshMeasuresTest, ClosedWindingChecksItsInput) {
    Mesh broken = unitCube();
    broken.indices[0] = 99;
    EXPECT_THROW((void)closedWinding(broken), DataError);
}

} // namespace
} // namespace marion
