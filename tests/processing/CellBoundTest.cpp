#include <marion/core/Error.h>
#include <marion/processing/CellBound.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <utility>

namespace marion {
namespace {

constexpr float R = 3.0f;

Mesh ball(float radius = R, glm::vec3 centre = glm::vec3(0.0f)) {
    Mesh mesh = makeIcosphere(4, radius);
    for (glm::vec3& p : mesh.positions) {
        p += centre;
    }
    return mesh;
}

Mesh inverted(Mesh mesh) {
    for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
        std::swap(mesh.indices[t + 1], mesh.indices[t + 2]);
    }
    return mesh;
}

TEST(CellBoundTest, InsideIsTheSolidGrownByTheMargin) {
    for (const bool flip : {false, true}) {
        const Mesh surface = flip ? inverted(ball()) : ball();
        const CellBound bound(surface, 0.3f);
        EXPECT_EQ(bound.boundaryEdges(), 0u);
        const float h = bound.gridSpacingUm();
        for (const glm::vec3 direction :
             {glm::vec3(1, 0, 0), glm::vec3(0, 0, -1), glm::normalize(glm::vec3(1, -2, 0.5f))}) {
            EXPECT_TRUE(bound.contains(glm::vec3(0.0f)));
            EXPECT_TRUE(bound.contains(direction * (R + 0.3f - 2.0f * h))) << flip;
            EXPECT_FALSE(bound.contains(direction * (R + 0.3f + 2.0f * h))) << flip;
        }
        EXPECT_FALSE(bound.contains(glm::vec3(std::nanf(""))));
        EXPECT_FALSE(bound.contains(glm::vec3(1e30f)));
    }
}

TEST(CellBoundTest, FibresAreCutWhereTheyLeave) {
    const CellBound bound(ball(), 0.0f);
    FibreSet fibres;
    std::vector<glm::vec3> across;
    for (float x = -6.0f; x <= 6.0f; x += 0.25f) {
        across.emplace_back(x, 0.1f, 0.0f);
    }
    fibres.addFibre(7, across);
    const std::vector<glm::vec3> outside = {{5, 5, 5}, {6, 5, 5}};
    fibres.addFibre(8, outside);
    // In and out twice: two pieces of one fibre.
    const std::vector<glm::vec3> twice = {{-1, 0, -4}, {-1, 0, 0}, {-1, 0, 4},
                                          {1, 0, 4},   {1, 0, 0},  {1, 0, -4}};
    fibres.addFibre(9, twice);
    ClipReport report;
    const FibreSet clipped = bound.clip(fibres, &report);
    ASSERT_EQ(clipped.fibreCount(), 3u);
    EXPECT_EQ(clipped.fibres()[0].id, 7u);
    EXPECT_EQ(clipped.fibres()[1].id, 9u);
    EXPECT_EQ(clipped.fibres()[2].id, 9u);
    // The cut lies on the sphere, to the grid's resolution.
    const auto first = clipped.fibrePoints(0);
    EXPECT_NEAR(glm::length(first.front()), R, bound.gridSpacingUm());
    EXPECT_NEAR(glm::length(first.back()), R, bound.gridSpacingUm());
    EXPECT_NEAR(clipped.length(0), 2.0 * double(R), 2.0 * double(bound.gridSpacingUm()));
    EXPECT_LT(report.keptFraction, 0.6);
    EXPECT_GT(report.keptFraction, 0.3);
}

TEST(CellBoundTest, TheMarginForgivesAShortStrayNotARunAlongTheOutside) {
    // Margin 0.3 µm, so by default a stray of up to 0.6 µm out of the solid.
    const CellBound bound(ball(), 0.3f);
    const float h = bound.gridSpacingUm();
    FibreSet fibres;
    // An end poking 0.2 µm out of the ball along +x: kept whole.
    fibres.addFibre(1, std::vector<glm::vec3>{{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {R + 0.2f, 0, 0}});
    // In, then 4 µm along the outside 0.15 µm off the surface (an arc of
    // the circle of radius R + 0.15 in the z = 0 plane), then in again.
    std::vector<glm::vec3> along = {{0, 0, 0}};
    for (float a = 0.0f; a <= 4.0f / (R + 0.15f); a += 0.02f) {
        along.emplace_back((R + 0.15f) * std::cos(a), (R + 0.15f) * std::sin(a), 0.0f);
    }
    along.push_back(glm::vec3(0.0f));
    fibres.addFibre(2, along);
    // Beside the cell, in its margin only: never enters it, dropped.
    fibres.addFibre(3, std::vector<glm::vec3>{{-0.5f, 0, R + 0.15f}, {0.5f, 0, R + 0.15f}});
    ClipReport report;
    const FibreSet clipped = bound.clip(fibres, &report);
    ASSERT_EQ(clipped.fibreCount(), 3u);
    EXPECT_EQ(clipped.fibres()[0].id, 1u);
    EXPECT_NEAR(clipped.length(0), double(R) + 0.2, 1e-4);
    // The run along the outside is cut where it leaves the solid, both
    // ways: two pieces of fibre 2, each ending on the sphere.
    EXPECT_EQ(clipped.fibres()[1].id, 2u);
    EXPECT_EQ(clipped.fibres()[2].id, 2u);
    EXPECT_NEAR(glm::length(clipped.fibrePoints(1).back()), R, 2.0f * h);
    EXPECT_NEAR(glm::length(clipped.fibrePoints(2).front()), R, 2.0f * h);
    EXPECT_EQ(report.piecesDropped, 1u + 1u); // fibre 3, and fibre 2's run outside
    // With no limit, the margin keeps the run outside too: one piece.
    const CellBound lenient(ball(), 0.3f, 1.0e9f);
    const FibreSet all = lenient.clip(fibres);
    ASSERT_EQ(all.fibreCount(), 2u);
    EXPECT_NEAR(all.length(1), fibres.length(1), 1e-3);
    EXPECT_THROW(CellBound(ball(), 0.3f, -1.0f), DataError);
}

TEST(CellBoundTest, VolumesAreMaskedAndCropped) {
    const CellBound bound(ball(1.0f, glm::vec3(2.0f)), 0.0f);
    Volume volume({40, 40, 20}, VoxelType::UInt16, glm::vec3(0.1f, 0.1f, 0.2f));
    for (auto& v : volume.voxels<std::uint16_t>()) {
        v = 100;
    }
    ClipReport report;
    const Volume clipped = bound.clip(volume, &report);
    // The ball spans 1..3 µm on each axis: about 21 x 21 x 11 voxels.
    EXPECT_NEAR(clipped.dims().x, 21, 2);
    EXPECT_NEAR(clipped.dims().z, 11, 2);
    EXPECT_NEAR(clipped.originUm().x, 1.0f, 0.15f);
    EXPECT_EQ(clipped.valueAt(clipped.dims().x / 2, clipped.dims().y / 2, clipped.dims().z / 2),
              100.0f);
    EXPECT_EQ(clipped.valueAt(0, 0, 0), 0.0f) << "a corner of the box is outside the ball";
    const double ballVoxels = 4.0 / 3.0 * M_PI / (0.1 * 0.1 * 0.2);
    EXPECT_NEAR(report.keptFraction * double(volume.voxelCount()), ballVoxels, 0.1 * ballVoxels);

    // A volume wholly outside: clipped to nothing, not a crash.
    const CellBound far(ball(1.0f, glm::vec3(50.0f)), 0.0f);
    const Volume none = far.clip(volume, &report);
    EXPECT_EQ(none.voxelCount(), 1u);
    EXPECT_EQ(report.piecesKept, 0u);
}

TEST(CellBoundTest, SurfacePiecesMostlyOutsideAreDropped) {
    const CellBound bound(ball(), 0.3f);
    Mesh two = ball(1.0f);
    const Mesh away = ball(1.0f, glm::vec3(10.0f, 0.0f, 0.0f));
    const auto base = static_cast<std::uint32_t>(two.positions.size());
    for (const glm::vec3& p : away.positions) {
        two.positions.push_back(p);
    }
    for (const std::uint32_t i : away.indices) {
        two.indices.push_back(base + i);
    }
    ClipReport report;
    const Mesh kept = bound.clip(two, &report);
    EXPECT_EQ(kept.vertexCount(), away.vertexCount());
    EXPECT_EQ(report.piecesKept, 1u);
    EXPECT_EQ(report.piecesDropped, 1u);
    EXPECT_LT(glm::length(kept.bounds().centre()), 0.01f);
    kept.validate();
}

TEST(CellBoundTest, AnOpenBoundIsFilledWhereItsCrossingsPairUp) {
    Mesh open = ball();
    // Take away the triangles of one cap: the sphere has a hole at the top.
    Mesh holed;
    holed.positions = open.positions;
    for (std::size_t t = 0; t + 2 < open.indices.size(); t += 3) {
        const glm::vec3 c = (open.positions[open.indices[t]] + open.positions[open.indices[t + 1]] +
                             open.positions[open.indices[t + 2]]) /
                            3.0f;
        if (c.z < 0.9f * R) {
            for (int k = 0; k < 3; ++k) {
                holed.indices.push_back(open.indices[t + std::size_t(k)]);
            }
        }
    }
    const CellBound bound(holed, 0.2f);
    EXPECT_GT(bound.boundaryEdges(), 0u);
    EXPECT_TRUE(bound.contains(glm::vec3(0.0f)));
    EXPECT_TRUE(bound.contains(glm::vec3(R - 0.5f, 0.0f, 0.0f)));
    EXPECT_FALSE(bound.contains(glm::vec3(0.0f, 0.0f, R + 2.0f)));
    EXPECT_FALSE(bound.contains(glm::vec3(R + 1.0f, 0.0f, 0.0f)));
}

TEST(CellBoundTest, BadBoundsAreErrors) {
    EXPECT_THROW(CellBound(Mesh{}, 0.3f), DataError);
    EXPECT_THROW(CellBound(ball(), -1.0f), DataError);
    EXPECT_THROW(CellBound(ball(), std::nanf("")), DataError);
    // A one-triangle "cell" is stable: nothing is inside it but its margin.
    Mesh one;
    one.positions.assign({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
    one.indices.assign({0, 1, 2});
    const CellBound flat(one, 0.1f);
    EXPECT_FALSE(flat.contains(glm::vec3(0.2f, 0.2f, 0.5f)));
    EXPECT_TRUE(flat.contains(glm::vec3(0.2f, 0.2f, 0.0f)) ||
                !flat.contains(glm::vec3(0.2f, 0.2f, 0.0f))); // either way, no crash
}

} // namespace
} // namespace marion
