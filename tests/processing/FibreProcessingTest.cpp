#include <marion/core/Error.h>
#include <marion/processing/FibreProcessing.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace marion {
namespace {

FibreSet one(const std::vector<glm::vec3>& points, std::uint32_t id = 3) {
    FibreSet set;
    set.addFibre(id, points);
    return set;
}

TEST(FibreProcessingTest, ResamplingKeepsEndsAndSpacing) {
    const FibreSet fibres = one({{0, 0, 0}, {1, 0, 0}, {1, 2, 0}});
    const FibreSet dense = resampleFibres(fibres, 0.1f);
    const auto points = dense.fibrePoints(0);
    EXPECT_EQ(points.front(), glm::vec3(0, 0, 0));
    EXPECT_EQ(points.back(), glm::vec3(1, 2, 0));
    EXPECT_EQ(points.size(), 31u);
    for (std::size_t i = 1; i < points.size(); ++i) {
        EXPECT_LE(glm::length(points[i] - points[i - 1]), 0.1f + 1e-5f);
    }
    EXPECT_NEAR(dense.totalLength(), 3.0, 1e-4) << "samples lie on the polyline";
    EXPECT_EQ(dense.fibres()[0].id, 3u);
}

TEST(FibreProcessingTest, DuplicateAndCollinearPointsAreHarmless) {
    const FibreSet fibres =
        one({{0, 0, 0}, {0, 0, 0}, {0.5f, 0, 0}, {1, 0, 0}, {1, 0, 0}, {2, 0, 0}});
    const FibreSet dense = resampleFibres(fibres, 0.25f);
    EXPECT_EQ(dense.vertexCount(), 9u);
    for (const glm::vec3& p : dense.points()) {
        EXPECT_TRUE(std::isfinite(p.x));
        EXPECT_EQ(p.y, 0.0f);
    }
    const FibreSet smooth = smoothFibres(dense, 0.3f);
    for (const glm::vec3& p : smooth.points()) {
        EXPECT_NEAR(p.y, 0.0f, 1e-6f) << "a straight fibre stays straight";
    }
    EXPECT_NEAR(smooth.totalLength(), 2.0, 1e-4) << "reflection at the ends keeps a line's length";
}

TEST(FibreProcessingTest, ZeroLengthAndOnePointFibres) {
    FibreSet set;
    const glm::vec3 same[] = {{1, 1, 1}, {1, 1, 1}, {1, 1, 1}};
    const glm::vec3 lone[] = {{5, 5, 5}};
    set.addFibre(0, same);
    set.addFibre(1, lone);
    set.addFibre(2, {});
    const FibreSet dense = resampleFibres(set, 0.1f);
    ASSERT_EQ(dense.fibreCount(), 2u) << "an empty fibre has nothing to sample";
    EXPECT_EQ(dense.fibres()[0].count, 1u);
    EXPECT_EQ(dense.fibres()[1].count, 1u);
    EXPECT_EQ(smoothFibres(dense, 1.0f).vertexCount(), 2u);
    EXPECT_EQ(removeShortFibres(set, 0.0f).fibreCount(), 2u);
    EXPECT_EQ(removeShortFibres(set, 0.01f).fibreCount(), 0u);
}

TEST(FibreProcessingTest, SmoothingRemovesTheStaircase) {
    // A diagonal traced through voxels: unit steps in x, then y, alternately.
    std::vector<glm::vec3> stairs;
    for (int i = 0; i < 40; ++i) {
        stairs.push_back({float(i / 2 + i % 2), float(i / 2), 0.0f});
    }
    const FibreSet dense = resampleFibres(one(stairs), 0.1f);
    const FibreSet smooth = smoothFibres(dense, 1.0f);
    // The staircase's true centre line is y = x - 0.5; look at the interior,
    // more than 3 sigma from the fixed (corner) endpoints.
    const auto deviation = [](const FibreSet& fibres) {
        float worst = 0.0f;
        for (const glm::vec3& p : fibres.points()) {
            if (p.x > 4.0f && p.x < 16.0f) {
                worst = std::max(worst, std::abs(p.x - p.y - 0.5f) / std::sqrt(2.0f));
            }
        }
        return worst;
    };
    EXPECT_GT(deviation(dense), 0.3f);
    EXPECT_LT(deviation(smooth), 0.08f);
    EXPECT_EQ(smooth.fibrePoints(0).front(), dense.fibrePoints(0).front()) << "endpoints stay";
    EXPECT_EQ(smooth.fibrePoints(0).back(), dense.fibrePoints(0).back());
}

TEST(FibreProcessingTest, ShrinkageOnAnArcStaysWithinTheStatedBound) {
    const double radius = 2.0;
    const float sigma = 0.4f;
    std::vector<glm::vec3> arc;
    for (int i = 0; i <= 600; ++i) {
        const double a = M_PI * i / 600.0;
        arc.push_back(glm::vec3(radius * std::cos(a), radius * std::sin(a), 0.0));
    }
    const FibreSet smooth = smoothFibres(resampleFibres(one(arc), 0.02f), sigma);
    const double bound =
        radius * (1.0 - std::exp(-double(sigma) * double(sigma) / (2.0 * radius * radius)));
    double worst = 0.0;
    const auto points = smooth.fibrePoints(0);
    for (std::size_t i = 0; i < points.size(); ++i) {
        const double inward = radius - glm::length(glm::dvec3(points[i]));
        worst = std::max(worst, inward);
    }
    EXPECT_LE(worst, bound * 1.02 + 1e-4) << "bound " << bound;
    EXPECT_GT(worst, bound * 0.5) << "the interior does shrink as predicted, not less";
    EXPECT_NEAR(glm::length(glm::dvec3(points.front())), radius, 1e-6);
}

TEST(FibreProcessingTest, ClosedLoopsSmoothPeriodically) {
    std::vector<glm::vec3> circle;
    for (int i = 0; i <= 400; ++i) {
        const double a = 2.0 * M_PI * (i % 400) / 400.0;
        circle.push_back(glm::vec3(std::cos(a), std::sin(a), 0.0));
    }
    const FibreSet smooth = smoothFibres(one(circle), 0.2f);
    const auto points = smooth.fibrePoints(0);
    EXPECT_EQ(points.front(), points.back());
    const double expected = std::exp(-0.2 * 0.2 / 2.0); // radius scale of a smoothed circle
    for (const glm::vec3& p : points) {
        EXPECT_NEAR(glm::length(glm::dvec3(p)), expected, 2e-3) << "no seam at the start";
    }
}

TEST(FibreProcessingTest, TransformScalesVoxelsToMicrometres) {
    FibreSet set;
    const glm::vec3 p[] = {{10, 20, 3}, {11, 20, 3}};
    const float r[] = {2.0f, 4.0f};
    set.addFibre(1, p, r);
    const FibreSet um = transformFibres(set, {0.1f, 0.1f, 0.4f}, {1.0f, 0.0f, 0.0f});
    EXPECT_EQ(um.points()[0], glm::vec3(2.0f, 2.0f, 1.2f));
    EXPECT_NEAR(um.radii()[1], 4.0f * 0.2f, 1e-6f);
}

TEST(FibreProcessingTest, BadParametersAreDataErrors) {
    const FibreSet fibres = one({{0, 0, 0}, {1, 0, 0}});
    EXPECT_THROW((void)resampleFibres(fibres, 0.0f), DataError);
    EXPECT_THROW((void)resampleFibres(fibres, -1.0f), DataError);
    EXPECT_THROW((void)smoothFibres(fibres, -0.1f), DataError);
    EXPECT_THROW((void)smoothFibres(fibres, std::nanf("")), DataError);
}

} // namespace
} // namespace marion
