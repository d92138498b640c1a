#include <marion/core/Error.h>
#include <marion/data/Mesh.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace marion {
namespace {

TEST(MeshTest, IcosphereCountsFollowTheSubdivisionLevel) {
    for (int s = 0; s <= 5; ++s) {
        const Mesh mesh = makeIcosphere(s);
        const std::size_t four = std::size_t{1} << (2 * s);
        EXPECT_EQ(mesh.vertexCount(), 10 * four + 2) << s;
        EXPECT_EQ(mesh.triangleCount(), 20 * four) << s;
        EXPECT_NO_THROW(mesh.validate());
    }
}

TEST(MeshTest, IcosphereLiesOnTheSphereWithUnitNormalsAndOutwardWinding) {
    const Mesh mesh = makeIcosphere(3, 2.5f);
    for (std::size_t i = 0; i < mesh.vertexCount(); ++i) {
        EXPECT_NEAR(glm::length(mesh.positions[i]), 2.5f, 1e-5f);
        EXPECT_NEAR(glm::length(mesh.normals[i]), 1.0f, 1e-5f);
        EXPECT_GT(glm::dot(mesh.normals[i], mesh.positions[i]), 0.0f);
    }
    for (std::size_t f = 0; f < mesh.indices.size(); f += 3) {
        const glm::vec3 a = mesh.positions[mesh.indices[f]];
        const glm::vec3 b = mesh.positions[mesh.indices[f + 1]];
        const glm::vec3 c = mesh.positions[mesh.indices[f + 2]];
        ASSERT_GT(glm::dot(glm::cross(b - a, c - a), a + b + c), 0.0f) << "triangle " << f / 3;
    }
    const Bounds bounds = mesh.bounds();
    EXPECT_NEAR(bounds.max.y, 2.5f, 0.2f);
    EXPECT_NEAR(glm::length(bounds.centre()), 0.0f, 1e-4f);
}

TEST(MeshTest, ChordErrorShrinksFourfoldPerLevel) {
    double previous = icosphereChordError(0);
    EXPECT_NEAR(previous, 1.0 - 0.7946544722917661,
                1e-6); // inradius of the unit icosahedron (float vertices)
    for (int s = 1; s <= 6; ++s) {
        const double error = icosphereChordError(s);
        EXPECT_GT(previous / error, 3.0) << s;
        EXPECT_LT(previous / error, 5.0) << s;
        previous = error;
    }
}

TEST(MeshTest, SubdivisionsForAnErrorAgreeWithTheMeshes) {
    for (int s = 0; s <= 7; ++s) {
        const double error = icosphereChordError(s);
        EXPECT_EQ(icosphereSubdivisionsFor(error * 1.000001), s) << s;
        if (s > 0) {
            EXPECT_EQ(icosphereSubdivisionsFor(error * 1.05), s)
                << "level " << s - 1 << " is coarser";
            EXPECT_GT(icosphereSubdivisionsFor(error * 0.999), s) << s;
        }
    }
    EXPECT_EQ(icosphereSubdivisionsFor(1.0), 0);
    EXPECT_EQ(icosphereSubdivisionsFor(0.0), 8);
    EXPECT_EQ(icosphereSubdivisionsFor(-1.0), 8);
}

TEST(MeshTest, ValidateNamesTheBrokenInvariant) {
    Mesh mesh = makeIcosphere(0);
    mesh.indices.push_back(0);
    EXPECT_THROW(mesh.validate(), DataError);
    mesh = makeIcosphere(0);
    mesh.indices[4] = 12;
    try {
        mesh.validate();
        ADD_FAILURE();
    } catch (const DataError& error) {
        EXPECT_NE(std::string(error.what()).find("index 4"), std::string::npos) << error.what();
    }
    mesh = makeIcosphere(0);
    mesh.normals.resize(mesh.normals.size() - 1);
    EXPECT_THROW(mesh.validate(), DataError);
    mesh = makeIcosphere(0);
    mesh.positions[3].y = std::numeric_limits<float>::infinity();
    EXPECT_THROW(mesh.validate(), DataError);
}

TEST(MeshTest, EmptyMeshHasZeroBounds) {
    const Bounds bounds = Mesh{}.bounds();
    EXPECT_EQ(bounds.radius(), 0.0f);
}

} // namespace
} // namespace marion

namespace marion {
namespace {

TEST(MeshTest, SolidCentroid) {
    Mesh ball = makeIcosphere(4, 2.0f);
    for (glm::vec3& p : ball.positions) {
        p += glm::vec3(1.0f, -2.0f, 3.0f);
    }
    const glm::vec3 c = solidCentroid(ball);
    EXPECT_NEAR(c.x, 1.0f, 1e-3f);
    EXPECT_NEAR(c.y, -2.0f, 1e-3f);
    EXPECT_NEAR(c.z, 3.0f, 1e-3f);
    EXPECT_EQ(solidCentroid(Mesh{}), glm::vec3(0.0f));
    // A flat triangle encloses nothing: the mean of its vertices.
    Mesh flat;
    flat.positions.assign({{0, 0, 0}, {3, 0, 0}, {0, 3, 0}});
    flat.indices.assign({0, 1, 2});
    EXPECT_EQ(solidCentroid(flat), glm::vec3(1.0f, 1.0f, 0.0f));
}

} // namespace
} // namespace marion
