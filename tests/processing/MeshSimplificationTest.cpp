#include "SurfaceTestSupport.h"

#include <marion/core/Error.h>
#include <marion/processing/IsoSurface.h>
#include <marion/processing/MeshMeasures.h>
#include <marion/processing/MeshSimplification.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace marion {
namespace {

// The iso-surface of a 2 µm ball on 0.1 µm voxels: an irregular marching-
// tetrahedra mesh of about 45 000 triangles, as simplification gets it.
Mesh isoBall(glm::vec3& centre) {
    const glm::ivec3 dims(48, 48, 48);
    const glm::vec3 voxel(0.1f);
    centre = glm::vec3(dims) * voxel * 0.5f + glm::vec3(0.013f, -0.021f, 0.007f);
    return extractIsoSurface(test::blurredBall(dims, voxel, centre, 2.0f, 0.15f), 0.5f);
}

void expectClosedSurface(const Mesh& mesh, std::size_t components, long long euler) {
    const MeshMeasures measures = measureMesh(mesh);
    EXPECT_TRUE(measures.watertight);
    EXPECT_EQ(measures.degenerateTriangles, 0u);
    const test::Topology topology = test::topologyOf(mesh);
    EXPECT_TRUE(topology.closedAndConsistent);
    EXPECT_EQ(topology.components, components);
    EXPECT_EQ(topology.euler, euler);
    EXPECT_EQ(topology.vertices, mesh.vertexCount()) << "unreferenced vertices are dropped";
    EXPECT_TRUE(test::finiteWithUnitNormals(mesh));
}

TEST(MeshSimplificationTest, BallDownToAThousandTrianglesStaysAClosedBall) {
    glm::vec3 centre;
    const Mesh ball = isoBall(centre);
    ASSERT_GT(ball.triangleCount(), 20000u);
    const double volumeBefore = measureMesh(ball).volumeUm3;
    const Mesh simple = simplifyMesh(ball, 1000);
    EXPECT_LE(simple.triangleCount(), 1000u);
    EXPECT_GE(simple.triangleCount(), 990u) << "the constraints leave a ball free to go on";
    expectClosedSurface(simple, 1, 2);
    // Bound: the volume changes by less than 1 % (it loses 0.4 %: quadrics
    // keep the vertices on the surface, the flat triangles cut inside it).
    EXPECT_NEAR(measureMesh(simple).volumeUm3 / volumeBefore, 1.0, 0.01);
    // No flips: every triangle faces away from the centre, well within 90°
    // of the sphere's normal where it lies (37° at most); vertices stay on
    // the surface.
    for (std::size_t f = 0; f < simple.triangleCount(); ++f) {
        const glm::dvec3 normal = glm::normalize(test::faceNormal(simple, f));
        const glm::dvec3 radial = glm::normalize(test::faceCentre(simple, f) - glm::dvec3(centre));
        EXPECT_GT(glm::dot(normal, radial), 0.8) << "triangle " << f;
    }
    for (std::size_t v = 0; v < simple.vertexCount(); ++v) {
        EXPECT_NEAR(glm::length(simple.positions[v] - centre), 2.0f, 0.05f) << "vertex " << v;
        EXPECT_GT(glm::dot(simple.normals[v], glm::normalize(simple.positions[v] - centre)), 0.9f);
    }
}

TEST(MeshSimplificationTest, MeshAlreadyBelowTheTargetIsReturnedUnchanged) {
    const Mesh sphere = makeIcosphere(3, 1.5f);
    for (const std::size_t target : {sphere.triangleCount(), sphere.triangleCount() + 1}) {
        const Mesh same = simplifyMesh(sphere, target);
        EXPECT_EQ(same.positions, sphere.positions);
        EXPECT_EQ(same.normals, sphere.normals);
        EXPECT_EQ(same.indices, sphere.indices);
    }
    const Mesh empty = simplifyMesh(Mesh{}, 10);
    EXPECT_EQ(empty.triangleCount(), 0u);
}

TEST(MeshSimplificationTest, TorusKeepsItsGenus) {
    const Volume volume = test::sampledVolume(
        {70, 70, 20}, glm::vec3(0.1f), glm::vec3(-3.5f, -3.5f, -1.0f), [](glm::vec3 p) {
            const double ring =
                std::hypot(static_cast<double>(p.x), static_cast<double>(p.y)) - 2.2;
            return 0.6 - std::hypot(ring, static_cast<double>(p.z));
        });
    const Mesh torus = extractIsoSurface(volume, 0.0f);
    ASSERT_EQ(test::topologyOf(torus).euler, 0);
    const double volumeBefore = measureMesh(torus).volumeUm3;
    for (const std::size_t target : {2000u, 400u}) {
        const Mesh simple = simplifyMesh(torus, target);
        EXPECT_LE(simple.triangleCount(), target);
        expectClosedSurface(simple, 1, 0);
        EXPECT_NEAR(measureMesh(simple).volumeUm3 / volumeBefore, 1.0, 0.05) << target;
    }
}

TEST(MeshSimplificationTest, TwoBallsStayTwoClosedComponents) {
    const Volume volume =
        test::sampledVolume({40, 20, 20}, glm::vec3(0.1f), glm::vec3(0.0f), [](glm::vec3 p) {
            const auto a = static_cast<double>(glm::length(p - glm::vec3(1.0f, 1.0f, 1.0f)));
            const auto b = static_cast<double>(glm::length(p - glm::vec3(2.9f, 1.0f, 1.0f)));
            return 0.8 - std::min(a, b);
        });
    const Mesh simple = simplifyMesh(extractIsoSurface(volume, 0.0f), 300);
    EXPECT_LE(simple.triangleCount(), 300u);
    expectClosedSurface(simple, 2, 4);
}

TEST(MeshSimplificationTest, TetrahedronCannotShrinkFurther) {
    Mesh tetrahedron;
    tetrahedron.positions.assign({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}});
    tetrahedron.indices.assign({0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3});
    ASSERT_GT(measureMesh(tetrahedron).volumeUm3, 0.0);
    const Mesh simple = simplifyMesh(tetrahedron, 0);
    EXPECT_EQ(simple.triangleCount(), 4u) << "as close to the target as a closed surface allows";
    expectClosedSurface(simple, 1, 2);
    // An icosahedron goes down to a tetrahedron at most.
    const Mesh fromIcosahedron = simplifyMesh(makeIcosphere(0), 0);
    EXPECT_GE(fromIcosahedron.triangleCount(), 4u);
    expectClosedSurface(fromIcosahedron, 1, 2);
}

TEST(MeshSimplificationTest, OpenMeshKeepsItsBoundary) {
    const Mesh sphere = makeIcosphere(4, 1.0f);
    Mesh cap;
    cap.positions = sphere.positions;
    for (std::size_t f = 0; f < sphere.triangleCount(); ++f) {
        if (test::faceCentre(sphere, f).z > 0.2) {
            for (std::size_t c = 0; c < 3; ++c) {
                cap.indices.push_back(sphere.indices[3 * f + c]);
            }
        }
    }
    const MeshMeasures before = measureMesh(cap);
    ASSERT_GT(before.boundaryEdges, 0u);
    const Mesh simple = simplifyMesh(cap, cap.triangleCount() / 4);
    EXPECT_LT(simple.triangleCount(), cap.triangleCount() / 2);
    const MeshMeasures after = measureMesh(simple);
    EXPECT_EQ(after.boundaryEdges, before.boundaryEdges);
    EXPECT_EQ(after.nonManifoldEdges, 0u);
    EXPECT_EQ(test::topologyOf(simple).euler, 1) << "still a disc";
    for (std::size_t f = 0; f < simple.triangleCount(); ++f) {
        EXPECT_GT(glm::dot(glm::normalize(test::faceNormal(simple, f)),
                           glm::normalize(test::faceCentre(simple, f))),
                  0.5)
            << "triangle " << f;
    }
}

TEST(MeshSimplificationTest, BrokenMeshesAreRejected) {
    Mesh mesh = makeIcosphere(2);
    mesh.indices[10] = static_cast<std::uint32_t>(mesh.vertexCount());
    EXPECT_THROW((void)simplifyMesh(mesh, 10), DataError);
    Mesh notFinite = makeIcosphere(2);
    notFinite.positions[4].x = std::numeric_limits<float>::infinity();
    EXPECT_THROW((void)simplifyMesh(notFinite, 10), DataError);
}

} // namespace
} // namespace marion
