// Footprints on screen: conservative for every point they bound, tight
// enough to be worth having, and safe on the hard cases (the near plane
// through the box, non-finite input, nothing to bound).
#include <marion/render/ScreenFootprint.h>

#include <glm/geometric.hpp>
#include <glm/vec4.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace marion {
namespace {

FrameView viewFrom(glm::vec3 eye, glm::vec3 target, Extent size, float near, float far) {
    Camera camera;
    camera.eye = eye;
    camera.target = target;
    return makeReversedZFrameView(camera, float(size.width) / float(size.height),
                                  DepthRange{near, far});
}

// The pixel a world point's fragment centre would land in.
glm::ivec2 pixelOf(const FrameView& view, Extent size, glm::vec3 p) {
    const glm::vec4 clip = view.projection * view.view * glm::vec4(p, 1.0f);
    const glm::vec2 window =
        (glm::vec2(clip) / clip.w * 0.5f + 0.5f) * glm::vec2(size.width, size.height);
    return glm::ivec2(glm::floor(window));
}

bool holds(const PixelRect& r, glm::ivec2 p) {
    return p.x >= r.x && p.y >= r.y && p.x < r.x + r.width && p.y < r.y + r.height;
}

PagedArray<glm::vec3> pointsOf(const std::vector<glm::vec3>& points) {
    PagedArray<glm::vec3> paged;
    for (const glm::vec3& p : points) {
        paged.push_back(p);
    }
    return paged;
}

TEST(ScreenFootprintTest, HoldsEveryPointOfTheBoxThatLandsInTheFrame) {
    std::mt19937 random(7);
    std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
    const Extent size{320, 180};
    for (int trial = 0; trial < 50; ++trial) {
        const glm::vec3 lo(unit(random) * 5.0f, unit(random) * 5.0f, unit(random) * 5.0f);
        const glm::vec3 hi = lo + glm::vec3(1.0f + 4.0f * std::abs(unit(random)),
                                            0.5f + 3.0f * std::abs(unit(random)),
                                            2.0f + 2.0f * std::abs(unit(random)));
        const glm::vec3 eye = glm::vec3(unit(random), unit(random), unit(random)) * 20.0f +
                              glm::vec3(0.0f, 0.0f, 40.0f);
        const FrameView view = viewFrom(eye, (lo + hi) * 0.5f, size, 0.5f, 200.0f);
        const PixelRect rect = screenFootprint(view, size, lo, hi);
        ASSERT_FALSE(rect.empty());
        for (int i = 0; i < 500; ++i) {
            const glm::vec3 t(0.5f + 0.5f * unit(random), 0.5f + 0.5f * unit(random),
                              0.5f + 0.5f * unit(random));
            const glm::ivec2 pixel = pixelOf(view, size, lo + t * (hi - lo));
            if (holds(PixelRect::of(size), pixel)) {
                ASSERT_TRUE(holds(rect, pixel))
                    << "trial " << trial << " pixel " << pixel.x << "," << pixel.y;
            }
        }
        // Not the whole frame for a box well in front of a distant eye.
        EXPECT_LT(rect.width * rect.height, size.width * size.height) << "trial " << trial;
    }
}

TEST(ScreenFootprintTest, TheNearPlaneThroughTheBoxGivesTheWholeFrame) {
    const Extent size{64, 48};
    const FrameView view = viewFrom({0, 0, 10}, {0, 0, 0}, size, 1.0f, 100.0f);
    EXPECT_EQ(screenFootprint(view, size, {-1, -1, 8.5f}, {1, 1, 9.5f}), PixelRect::of(size))
        << "eye depths 0.5 to 1.5 straddle the near plane at 1";
    EXPECT_EQ(screenFootprint(view, size, {-1, -1, 5}, {1, 1, 20}), PixelRect::of(size))
        << "the eye inside the box";
}

TEST(ScreenFootprintTest, ABoxWhollyNearerOrBehindOrOffToTheSideIsEmpty) {
    const Extent size{64, 48};
    const FrameView view = viewFrom({0, 0, 10}, {0, 0, 0}, size, 1.0f, 100.0f);
    EXPECT_TRUE(screenFootprint(view, size, {-1, -1, 20}, {1, 1, 30}).empty()) << "behind";
    EXPECT_TRUE(screenFootprint(view, size, {-0.1f, -0.1f, 9.2f}, {0.1f, 0.1f, 9.5f}).empty())
        << "between the eye and the near plane";
    EXPECT_TRUE(screenFootprint(view, size, {300, 0, 0}, {310, 1, 1}).empty()) << "to the right";
    EXPECT_TRUE(screenFootprint(view, size, {1, 1, 1}, {0, 0, 0}).empty()) << "lo above hi";
}

TEST(ScreenFootprintTest, NonFiniteInputGivesTheWholeFrame) {
    const Extent size{64, 48};
    const FrameView view = viewFrom({0, 0, 10}, {0, 0, 0}, size, 1.0f, 100.0f);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float inf = std::numeric_limits<float>::infinity();
    EXPECT_EQ(screenFootprint(view, size, {nan, 0, 0}, {1, 1, 1}), PixelRect::of(size));
    EXPECT_EQ(screenFootprint(view, size, {0, 0, 0}, {inf, 1, 1}), PixelRect::of(size));
    const Bounds box{{0, 0, 0}, {1, 1, 1}};
    EXPECT_EQ(screenFootprint(view, size, std::span<const Bounds>(&box, 1), nan),
              PixelRect::of(size))
        << "a margin that is not a number";
    EXPECT_TRUE(screenFootprint(view, size, std::span<const Bounds>()).empty()) << "no boxes";
    EXPECT_TRUE(screenFootprint(view, {}, {0, 0, 0}, {1, 1, 1}).empty()) << "no frame";
}

TEST(ScreenFootprintTest, AMarginHoldsWhatLiesThatFarAround) {
    const Extent size{200, 200};
    const FrameView view = viewFrom({3, 2, 12}, {0, 0, 0}, size, 0.5f, 100.0f);
    const Bounds box{{-1, -1, -1}, {1, 1, 1}};
    const PixelRect rect = screenFootprint(view, size, std::span<const Bounds>(&box, 1), 0.75f);
    std::mt19937 random(3);
    std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
    for (int i = 0; i < 2000; ++i) {
        glm::vec3 offset(unit(random), unit(random), unit(random));
        offset = glm::normalize(offset) * 0.75f;
        const glm::vec3 onBox = glm::clamp(
            glm::vec3(unit(random), unit(random), unit(random)) * 2.0f, box.min, box.max);
        ASSERT_TRUE(holds(rect, pixelOf(view, size, onBox + offset)));
    }
}

TEST(ScreenFootprintTest, ClusterBoxesHoldEveryPointAndBoundASphereTighter) {
    // Points on a sphere seen from an angle: the one bounding box projects
    // to a rectangle well outside the disk, the cluster boxes hug it.
    std::vector<glm::vec3> sphere;
    for (int i = 0; i < 4000; ++i) {
        const float z = 1.0f - 2.0f * (float(i) + 0.5f) / 4000.0f;
        const float a = 2.39996323f * float(i);
        const float r = std::sqrt(1.0f - z * z);
        sphere.emplace_back(10.0f * r * std::cos(a), 10.0f * r * std::sin(a), 10.0f * z);
    }
    const PagedArray<glm::vec3> points = pointsOf(sphere);
    const std::vector<Bounds> boxes = clusterBounds(points, 8);
    ASSERT_FALSE(boxes.empty());
    EXPECT_LE(boxes.size(), 512u);
    const Bounds whole = boundsOf(points);
    for (const glm::vec3& p : sphere) {
        bool inside = false;
        for (const Bounds& b : boxes) {
            inside = inside || (glm::all(glm::greaterThanEqual(p, b.min)) &&
                                glm::all(glm::lessThanEqual(p, b.max)));
        }
        ASSERT_TRUE(inside);
    }
    for (const Bounds& b : boxes) {
        EXPECT_TRUE(glm::all(glm::greaterThanEqual(b.min, whole.min)) &&
                    glm::all(glm::lessThanEqual(b.max, whole.max)));
    }
    const Extent size{400, 400};
    const FrameView view = viewFrom({30, 25, 35}, {0, 0, 0}, size, 1.0f, 200.0f);
    const PixelRect loose = screenFootprint(view, size, whole.min, whole.max);
    const PixelRect tight = screenFootprint(view, size, boxes);
    EXPECT_LT(double(tight.width) * tight.height, 0.8 * double(loose.width) * loose.height);
    for (const glm::vec3& p : sphere) {
        ASSERT_TRUE(holds(tight, pixelOf(view, size, p)));
    }
}

TEST(ScreenFootprintTest, ClusterBoundsOfHardInput) {
    EXPECT_TRUE(clusterBounds(PagedArray<glm::vec3>()).empty());
    const std::vector<Bounds> one = clusterBounds(pointsOf({{1, 2, 3}}));
    ASSERT_EQ(one.size(), 1u);
    EXPECT_EQ(one[0].min, glm::vec3(1, 2, 3));
    // Flat in z, and a point on the far face of the grid.
    const std::vector<Bounds> flat = clusterBounds(pointsOf({{0, 0, 5}, {4, 4, 5}, {4, 0, 5}}), 2);
    EXPECT_EQ(flat.size(), 3u);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const std::vector<Bounds> broken = clusterBounds(pointsOf({{0, 0, 0}, {nan, 1, 1}}));
    ASSERT_EQ(broken.size(), 1u) << "one box that a footprint turns into the whole frame";
    const Extent size{32, 32};
    const FrameView view = viewFrom({0, 0, 10}, {0, 0, 0}, size, 1.0f, 100.0f);
    EXPECT_EQ(screenFootprint(view, size, broken), PixelRect::of(size));
}

} // namespace
} // namespace marion
