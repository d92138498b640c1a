// The runs of spheres that the metaball impostors are drawn by
// (SphereRuns.h): every vertex on the stride of one level-0 run, a binary
// tree per fibre with nested bounds, and, for any level a frame allows per
// run, the shader's rule (drawn where its level is allowed and its parent's
// is not) draws both ends of every fibre and no gap wider than the allowed
// spacing.
#include <marion/data/FibreSet.h>
#include <marion/render/SphereRuns.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <set>
#include <vector>

namespace marion {
namespace {

std::vector<glm::vec3> wiggle(int count, float step, float phase) {
    std::vector<glm::vec3> points;
    float along = 0.0f;
    for (int i = 0; i < count; ++i) {
        // Uneven spacing, so the longest segment is not every segment.
        along += step * (i % 3 == 0 ? 1.0f : 0.4f);
        points.emplace_back(along, std::sin(along + phase), 0.3f * std::cos(2.0f * along));
    }
    return points;
}

// Fibres of 1 to 70 vertices (around the run length and its powers of two),
// with radii, and one fibre of zero length.
FibreSet testSet() {
    FibreSet set;
    std::uint32_t id = 0;
    for (const int count : {1, 2, 3, 4, 5, 6, 7, 8, 9, 15, 16, 17, 31, 33, 64, 70}) {
        const std::vector<glm::vec3> points = wiggle(count, 0.05f, static_cast<float>(id));
        std::vector<float> radii;
        for (int i = 0; i < count; ++i) {
            radii.push_back(0.1f + 0.01f * static_cast<float>((i * 5 + count) % 7));
        }
        set.addFibre(id++, points, radii);
    }
    set.addFibre(UINT32_MAX, std::vector<glm::vec3>(5, glm::vec3(2.0f)),
                 std::vector<float>(5, 0.2f));
    return set;
}

// The vertices a run draws: its stride, then the fibre's end off it.
std::vector<std::uint32_t> drawnVertices(const SphereRun& run) {
    std::vector<std::uint32_t> vertices;
    for (std::uint32_t i = 0; i < run.count; ++i) {
        vertices.push_back(run.first + (i << run.level));
    }
    if (run.endOffset != 0) {
        vertices.push_back(run.first + run.endOffset);
    }
    return vertices;
}

// The index range [first, end) of a run within its fibre's range.
std::pair<std::uint32_t, std::uint32_t> rangeOf(const SphereRun& run, const FibreRange& fibre) {
    const std::uint32_t end =
        std::min(run.first + (SPHERES_PER_RUN << run.level), fibre.first + fibre.count);
    return {run.first, end};
}

const FibreRange& fibreOf(const FibreSet& set, std::uint32_t vertex) {
    for (const FibreRange& range : set.fibres()) {
        if (vertex >= range.first && vertex < range.first + range.count) {
            return range;
        }
    }
    throw std::out_of_range("vertex outside every fibre");
}

TEST(SphereRunsTest, EveryVertexIsOnTheStrideOfOneLevelZeroRunOfItsFibre) {
    const FibreSet set = testSet();
    const std::vector<SphereRun> runs = buildSphereRuns(set);
    std::vector<int> seen(set.vertexCount(), 0);
    for (const SphereRun& run : runs) {
        const FibreRange& fibre = fibreOf(set, run.first);
        EXPECT_EQ(run.fibre, fibre.id == UINT32_MAX ? UINT32_MAX : fibre.id + 1)
            << "ids + 1, the largest saturating";
        EXPECT_GE(run.count, 1u);
        EXPECT_LE(run.count, SPHERES_PER_RUN);
        for (const std::uint32_t v : drawnVertices(run)) {
            EXPECT_LT(v, fibre.first + fibre.count) << "a run stays within its fibre";
        }
        if (run.level == 0) {
            EXPECT_EQ(run.endOffset, 0u);
            for (const std::uint32_t v : drawnVertices(run)) {
                ++seen[v];
            }
        }
    }
    for (std::size_t v = 0; v < seen.size(); ++v) {
        EXPECT_EQ(seen[v], 1) << "vertex " << v;
    }
}

TEST(SphereRunsTest, RunsFormOneTreePerFibreWithNestedBoundsAndRanges) {
    const FibreSet set = testSet();
    const std::vector<SphereRun> runs = buildSphereRuns(set);
    std::vector<int> children(runs.size(), 0);
    std::set<std::uint32_t> topFirsts;
    for (std::size_t i = 0; i < runs.size(); ++i) {
        const SphereRun& run = runs[i];
        const FibreRange& fibre = fibreOf(set, run.first);
        const auto [first, end] = rangeOf(run, fibre);
        const std::uint32_t local = first - fibre.first;
        EXPECT_EQ(local % (SPHERES_PER_RUN << run.level), 0u) << "ranges are aligned";
        const std::uint32_t last = fibre.first + fibre.count - 1;
        const bool holdsEnd = last < end && (last - first) % (1u << run.level) != 0;
        EXPECT_EQ(run.endOffset, holdsEnd ? last - first : 0u) << "run " << i;
        EXPECT_EQ(run.count, std::min(SPHERES_PER_RUN, ((end - first - 1) >> run.level) + 1));

        // The bound holds every centre of the range; the smallest radius.
        float minRadius = INFINITY;
        for (std::uint32_t v = first; v < end; ++v) {
            EXPECT_LE(glm::distance(glm::dvec3(glm::vec3(run.bound)), glm::dvec3(set.points()[v])),
                      static_cast<double>(run.bound.w))
                << "run " << i << ", vertex " << v;
            minRadius = std::min(minRadius, set.radii()[v]);
        }
        EXPECT_EQ(run.minRadius, minRadius);

        if (run.parent == NO_RUN) {
            EXPECT_TRUE(topFirsts.insert(run.first).second) << "one top run per fibre";
            EXPECT_EQ(first, fibre.first);
            EXPECT_EQ(end, fibre.first + fibre.count) << "the top run covers its fibre";
            continue;
        }
        ASSERT_LT(run.parent, runs.size());
        EXPECT_GT(run.parent, i) << "a parent comes after its children";
        const SphereRun& parent = runs[run.parent];
        ++children[run.parent];
        EXPECT_EQ(parent.level, run.level + 1);
        const auto [parentFirst, parentEnd] = rangeOf(parent, fibre);
        EXPECT_LE(parentFirst, first);
        EXPECT_GE(parentEnd, end);
        EXPECT_LE(
            glm::distance(glm::dvec3(glm::vec3(parent.bound)), glm::dvec3(glm::vec3(run.bound))) +
                static_cast<double>(run.bound.w),
            static_cast<double>(parent.bound.w) * (1.0 + 1.0e-12))
            << "a parent's bound holds its child's";
    }
    EXPECT_EQ(topFirsts.size(), set.fibreCount());
    for (std::size_t i = 0; i < runs.size(); ++i) {
        EXPECT_LE(children[i], 2);
        EXPECT_EQ(children[i] == 0, runs[i].level == 0) << "run " << i;
    }
}

// The shader's rule on the CPU, with the allowed level of each run from
// `allowed`: the vertices drawn, in order.
std::vector<std::uint32_t> drawn(const std::vector<SphereRun>& runs,
                                 const std::function<int(const SphereRun&)>& allowed) {
    std::vector<std::uint32_t> vertices;
    for (const SphereRun& run : runs) {
        const int level = static_cast<int>(run.level);
        if (level <= allowed(run) &&
            (run.parent == NO_RUN || level + 1 > allowed(runs[run.parent]))) {
            const std::vector<std::uint32_t> own = drawnVertices(run);
            vertices.insert(vertices.end(), own.begin(), own.end());
        }
    }
    std::sort(vertices.begin(), vertices.end());
    return vertices;
}

// A level that grows with distance from a plane (as the allowed spacing
// grows with depth), taken at the bound's nearest point: nested bounds give
// a parent at most its children's level.
int levelByDistance(const SphereRun& run, float scale) {
    const float nearest = std::max(run.bound.x - run.bound.w, 0.0f);
    return std::clamp(static_cast<int>(std::floor(std::log2(1.0f + nearest * scale))), 0, 30);
}

TEST(SphereRunsTest, AnyAllowedLevelsDrawBothEndsAndNoWiderGap) {
    const FibreSet set = testSet();
    const std::vector<SphereRun> runs = buildSphereRuns(set);
    for (const float scale : {0.0f, 1.0f, 4.0f, 16.0f, 1000.0f}) {
        const auto allowed = [scale](const SphereRun& run) {
            return levelByDistance(run, scale);
        };
        const std::vector<std::uint32_t> vertices = drawn(runs, allowed);
        EXPECT_TRUE(std::adjacent_find(vertices.begin(), vertices.end()) == vertices.end())
            << "no vertex drawn twice with nested bounds (scale " << scale << ")";
        for (const FibreRange& fibre : set.fibres()) {
            const std::uint32_t last = fibre.first + fibre.count - 1;
            EXPECT_TRUE(std::binary_search(vertices.begin(), vertices.end(), fibre.first));
            EXPECT_TRUE(std::binary_search(vertices.begin(), vertices.end(), last));
        }
        // Between two drawn neighbours i < j of a fibre, every vertex left
        // out lies in the range of a run whose allowed level L has
        // j - i <= 2^L: the spacing that level allows.
        for (std::size_t k = 0; k + 1 < vertices.size(); ++k) {
            const std::uint32_t i = vertices[k];
            const std::uint32_t j = vertices[k + 1];
            const FibreRange& fibre = fibreOf(set, i);
            if (j >= fibre.first + fibre.count || j == i + 1) {
                continue;
            }
            for (const SphereRun& run : runs) {
                const auto [first, end] = rangeOf(run, fibre);
                if (run.level == 0 && first <= i + 1 && i + 1 < end) {
                    EXPECT_LE(j - i, 1u << allowed(run)) << "gap " << i << "-" << j;
                }
            }
        }
    }
}

TEST(SphereRunsTest, AnyAllowedLevelsAtAllLeaveNoVertexOutsideADrawnRun) {
    // Levels with no order between parent and child (as rounding could
    // give): some spheres may be drawn twice, but none of a fibre's vertex
    // ranges is left without a drawn run.
    const FibreSet set = testSet();
    const std::vector<SphereRun> runs = buildSphereRuns(set);
    std::mt19937 random(7);
    for (int trial = 0; trial < 20; ++trial) {
        std::vector<int> levels(runs.size());
        for (int& level : levels) {
            level = static_cast<int>(random() % 6);
        }
        const auto allowed = [&](const SphereRun& run) {
            return levels[static_cast<std::size_t>(&run - runs.data())];
        };
        std::vector<int> covered(set.vertexCount(), 0);
        for (const SphereRun& run : runs) {
            const int level = static_cast<int>(run.level);
            if (level <= allowed(run) &&
                (run.parent == NO_RUN || level + 1 > allowed(runs[run.parent]))) {
                const auto [first, end] = rangeOf(run, fibreOf(set, run.first));
                for (std::uint32_t v = first; v < end; ++v) {
                    ++covered[v];
                }
            }
        }
        for (std::size_t v = 0; v < covered.size(); ++v) {
            ASSERT_GE(covered[v], 1) << "vertex " << v << ", trial " << trial;
        }
    }
}

TEST(SphereRunsTest, ShortFibresAndSetsWithoutRadii) {
    FibreSet set;
    set.addFibre(1, std::vector<glm::vec3>{{0.0f, 0.0f, 0.0f}});
    constexpr std::uint32_t N = SPHERES_PER_RUN + 2;
    set.addFibre(2, wiggle(static_cast<int>(N), 0.1f, 0.0f));
    const std::vector<SphereRun> runs = buildSphereRuns(set);
    // One vertex: one run. SPHERES_PER_RUN + 2: level-0 runs of
    // SPHERES_PER_RUN and 2 vertices, and a top run of every second vertex
    // with the last one (odd) off its stride.
    ASSERT_EQ(runs.size(), 4u);
    EXPECT_EQ(runs[0].count, 1u);
    EXPECT_EQ(runs[0].parent, NO_RUN);
    EXPECT_EQ(runs[0].bound.w, std::nextafter(0.0f, 1.0f)) << "a point, rounded outwards";
    EXPECT_EQ(runs[0].longestSegment, 0.0f);
    EXPECT_EQ(runs[1].count, SPHERES_PER_RUN);
    EXPECT_EQ(runs[2].count, 2u);
    EXPECT_EQ(runs[1].parent, 3u);
    EXPECT_EQ(runs[2].parent, 3u);
    EXPECT_EQ(runs[3].level, 1u);
    EXPECT_EQ(runs[3].first, 1u);
    EXPECT_EQ(runs[3].count, N / 2);
    EXPECT_EQ(runs[3].endOffset, N - 1);
    for (const SphereRun& run : runs) {
        EXPECT_EQ(run.minRadius, 0.0f) << "no radii: the style's radius applies";
    }
    EXPECT_TRUE(buildSphereRuns(FibreSet{}).empty());
}

} // namespace
} // namespace marion
