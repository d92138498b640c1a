// The frame cache (server/src/FrameCache.h): keys that name the whole render
// state and nothing else, an LRU that stays within its bytes, single flight
// for renders in flight, and invalidation by generation.
#include "FrameCache.h"
#include "RenderService.h"

#include <marion/data/CellData.h>
#include <marion/scenes/CellScene.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace marion::server {
namespace {

std::shared_ptr<const ParameterSchema> schema() {
    CellData cell;
    cell.layers.push_back({"membrane", LayerKind::Surface, {}, {}, {}, {}});
    cell.layers.push_back({"mitochondria", LayerKind::Fibres, {}, {}, {}, {}});
    static const auto result = makeCellSchema(cell);
    return result;
}

RenderMessage message() {
    RenderMessage m;
    m.id = 1;
    m.width = 640;
    m.height = 360;
    Camera camera;
    camera.eye = {0.0f, -30.0f, 12.0f};
    camera.target = {0.0f, 0.0f, 0.0f};
    camera.up = {0.0f, 0.0f, 1.0f};
    m.camera = camera;
    return m;
}

std::string key(const RenderMessage& m, std::uint64_t generation = 1) {
    return frameKey(m, schema(), 20.0f, 85, generation);
}

CachedFrame frame(std::size_t bytes, std::uint64_t id = 1) {
    CachedFrame f;
    f.info.id = id;
    f.jpeg = std::make_shared<const std::vector<std::uint8_t>>(bytes, std::uint8_t{7});
    return f;
}

TEST(FrameKeyTest, NamesTheWholeStateAndNothingElse) {
    const RenderMessage base = message();
    const std::string k = key(base);
    ASSERT_FALSE(k.empty());

    RenderMessage other = base;
    other.id = 99; // the id is not state
    EXPECT_EQ(key(other), k);
    other.params = {{"membrane.visible", true}}; // a default named explicitly
    EXPECT_EQ(key(other), k);

    const auto differs = [&](auto change) {
        RenderMessage m = base;
        change(m);
        return key(m) != k;
    };
    EXPECT_TRUE(differs([](RenderMessage& m) { m.width = 641; }));
    EXPECT_TRUE(differs([](RenderMessage& m) { m.height = 361; }));
    EXPECT_TRUE(differs([](RenderMessage& m) { m.quality = 85; })); // explicit vs default
    EXPECT_TRUE(differs([](RenderMessage& m) { m.preset = QualityPreset::Low; }));
    EXPECT_TRUE(differs([](RenderMessage& m) { m.camera.reset(); }));
    EXPECT_TRUE(differs([](RenderMessage& m) { m.camera->eye.z += 0.01f; }));
    EXPECT_TRUE(differs([](RenderMessage& m) { m.camera->fovDeg = 41.0f; }));
    EXPECT_TRUE(differs([](RenderMessage& m) { m.params = {{"membrane.visible", false}}; }));
    EXPECT_TRUE(differs([](RenderMessage& m) { m.params = {{"effects.fog", 0.2}}; }));
    EXPECT_NE(key(base, 2), k); // another generation
}

TEST(FrameKeyTest, FloatNoiseBelowTheQuantisationIsTheSameState) {
    const RenderMessage base = message();
    RenderMessage noisy = base;
    noisy.camera->eye.x = 1e-7f;
    noisy.camera->eye.y = std::nextafter(-30.0f, 0.0f);
    noisy.camera->target.z = -0.0f;
    noisy.camera->up = {0.0f, 0.0f, 2.0f}; // the same direction, not unit length
    EXPECT_EQ(key(noisy), key(base));
}

TEST(FrameKeyTest, HardCamerasStillMakeKeys) {
    RenderMessage far = message();
    far.camera->eye = {1e30f, -1e30f, 1e29f}; // the protocol's bound on coordinates
    EXPECT_FALSE(key(far).empty());
    EXPECT_NE(key(far), key(message()));
    // A cell of size 0 does not divide by zero.
    EXPECT_FALSE(frameKey(message(), schema(), 0.0f, 85, 1).empty());
}

TEST(FrameKeyTest, AStateTheSchemaRefusesHasNoKey) {
    RenderMessage m = message();
    m.params = {{"effects.fog", 5.0}};
    EXPECT_TRUE(key(m).empty());
}

TEST(FrameCacheTest, AHitReturnsTheFrameThatWasKept) {
    FrameCache cache(1 << 20);
    const std::string k = key(message());
    EXPECT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Lead);
    EXPECT_TRUE(cache.complete(k, frame(1000, 5), true).empty());
    const FrameCache::Lookup hit = cache.lookup(k, {});
    ASSERT_EQ(hit.outcome, FrameCache::Outcome::Hit);
    EXPECT_EQ(hit.frame.jpeg->size(), 1000u);
    EXPECT_EQ(hit.frame.info.id, 5u);
    const FrameCacheStats stats = cache.stats();
    EXPECT_EQ(stats.hits, 1u);
    EXPECT_EQ(stats.misses, 1u);
    EXPECT_EQ(stats.entries, 1u);
    EXPECT_EQ(stats.inFlight, 0u);
}

TEST(FrameCacheTest, RendersInFlightAreSharedAndTheirWaitersReturned) {
    FrameCache cache(1 << 20);
    const std::string k = key(message());
    ASSERT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Lead);
    for (std::uint64_t id = 2; id <= 4; ++id) {
        RenderMessage m = message();
        m.id = id;
        EXPECT_EQ(cache.lookup(k, {nullptr, m, {}}).outcome, FrameCache::Outcome::Joined);
    }
    EXPECT_EQ(cache.stats().inFlight, 1u);
    const std::vector<FrameWaiter> waiters = cache.complete(k, frame(10), true);
    ASSERT_EQ(waiters.size(), 3u);
    EXPECT_EQ(waiters[0].message.id, 2u);
    EXPECT_EQ(waiters[2].message.id, 4u);
    EXPECT_EQ(cache.stats().shared, 3u);
    EXPECT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Hit);
}

TEST(FrameCacheTest, AnAbandonedRenderHandsBackItsWaitersAndKeepsNothing) {
    FrameCache cache(1 << 20);
    const std::string k = key(message());
    ASSERT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Lead);
    ASSERT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Joined);
    EXPECT_EQ(cache.abandon(k).size(), 1u);
    // Nobody leads it now: the next one does.
    EXPECT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Lead);
}

TEST(FrameCacheTest, AWaiterThatLeavesIsNotAnswered) {
    FrameCache cache(1 << 20);
    const std::string k = key(message());
    ASSERT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Lead);
    const auto mailbox = std::make_shared<RenderMailbox>(std::weak_ptr<FrameSink>());
    RenderMessage m = message();
    m.id = 9;
    ASSERT_EQ(cache.lookup(k, {mailbox, m, {}}).outcome, FrameCache::Outcome::Joined);
    EXPECT_EQ(cache.leave(k, mailbox.get()), std::optional<std::uint64_t>(9));
    EXPECT_EQ(cache.leave(k, mailbox.get()), std::nullopt); // only once
    EXPECT_TRUE(cache.complete(k, frame(10), true).empty());
}

TEST(FrameCacheTest, TheLeastRecentlyUsedGoFirstAndTheBytesStayWithinTheBound) {
    // Room for three frames of 1000 bytes with their keys.
    const std::size_t keyBytes = key(message()).size();
    FrameCache cache(3 * (1000 + keyBytes + 8));
    std::vector<std::string> keys;
    for (int i = 0; i < 4; ++i) {
        RenderMessage m = message();
        m.width = 100 + i; // keys of one length
        keys.push_back(key(m));
        ASSERT_EQ(cache.lookup(keys.back(), {}).outcome, FrameCache::Outcome::Lead);
        (void)cache.complete(keys.back(), frame(1000), true);
        if (i == 2) {
            // Touch the first: the second is now the least recently used.
            ASSERT_EQ(cache.lookup(keys[0], {}).outcome, FrameCache::Outcome::Hit);
        }
    }
    const FrameCacheStats stats = cache.stats();
    EXPECT_LE(stats.bytes, stats.capacityBytes);
    EXPECT_EQ(stats.entries, 3u);
    EXPECT_EQ(stats.evictions, 1u);
    EXPECT_EQ(cache.lookup(keys[0], {}).outcome, FrameCache::Outcome::Hit);
    EXPECT_EQ(cache.lookup(keys[1], {}).outcome, FrameCache::Outcome::Lead); // evicted
    EXPECT_EQ(cache.lookup(keys[3], {}).outcome, FrameCache::Outcome::Hit);
}

TEST(FrameCacheTest, AFrameLargerThanTheCacheIsNotKeptAndEvictsNothing) {
    FrameCache cache(5000);
    const std::string small = key(message());
    ASSERT_EQ(cache.lookup(small, {}).outcome, FrameCache::Outcome::Lead);
    (void)cache.complete(small, frame(100), true);
    RenderMessage m = message();
    m.width = 4000;
    const std::string big = key(m);
    ASSERT_EQ(cache.lookup(big, {}).outcome, FrameCache::Outcome::Lead);
    (void)cache.complete(big, frame(10000), true);
    EXPECT_EQ(cache.lookup(small, {}).outcome, FrameCache::Outcome::Hit);
    EXPECT_EQ(cache.lookup(big, {}).outcome, FrameCache::Outcome::Lead);
    EXPECT_EQ(cache.stats().evictions, 0u);
}

TEST(FrameCacheTest, InvalidationDropsEverythingAndOldRendersAreNotKept) {
    FrameCache cache(1 << 20);
    const std::string old = key(message(), cache.generation());
    ASSERT_EQ(cache.lookup(old, {}).outcome, FrameCache::Outcome::Lead);
    (void)cache.complete(old, frame(10), true);
    // A render of the old generation in flight across the invalidation.
    RenderMessage m = message();
    m.width = 320;
    const std::string flying = key(m, cache.generation());
    ASSERT_EQ(cache.lookup(flying, {}).outcome, FrameCache::Outcome::Lead);
    cache.invalidate();
    EXPECT_EQ(cache.stats().entries, 0u);
    EXPECT_EQ(cache.stats().bytes, 0u);
    (void)cache.complete(flying, frame(10), true);
    EXPECT_EQ(cache.stats().entries, 0u); // finished for its waiters, never kept
    const std::string now = key(message(), cache.generation());
    EXPECT_NE(now, old);
    EXPECT_EQ(cache.lookup(now, {}).outcome, FrameCache::Outcome::Lead);
}

TEST(FrameCacheTest, AFrameNotToBeKeptIsOnlyShared) {
    FrameCache cache(1 << 20);
    const std::string k = key(message());
    ASSERT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Lead);
    ASSERT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Joined);
    EXPECT_EQ(cache.complete(k, frame(10), false).size(), 1u);
    EXPECT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Lead);
}

TEST(FrameCacheTest, CapacityZeroKeepsNothingButStillShares) {
    FrameCache cache(0);
    const std::string k = key(message());
    ASSERT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Lead);
    ASSERT_EQ(cache.lookup(k, {}).outcome, FrameCache::Outcome::Joined);
    EXPECT_EQ(cache.complete(k, frame(10), true).size(), 1u);
    EXPECT_EQ(cache.stats().entries, 0u);
}

// A frame that may be re-projected: rendered with `camera`.
CachedFrame warpable(const Camera& camera, std::size_t bytes = 100) {
    CachedFrame f = frame(bytes);
    auto warp = std::make_shared<WarpSource>();
    warp->camera = camera;
    warp->depthSize = {4, 2};
    warp->depth.assign(8, 1);
    f.warp = std::move(warp);
    return f;
}

// The message's camera orbited by `degrees` about z through its target.
RenderMessage orbited(float degrees) {
    RenderMessage m = message();
    const float a = degrees * 3.14159265f / 180.0f;
    const glm::vec3 offset = m.camera->eye - m.camera->target;
    m.camera->eye =
        m.camera->target + glm::vec3(std::cos(a) * offset.x - std::sin(a) * offset.y,
                                     std::sin(a) * offset.x + std::cos(a) * offset.y, offset.z);
    return m;
}

// Leads and completes `m`'s render with `f`, kept.
void keep(FrameCache& cache, const RenderMessage& m, CachedFrame f) {
    ASSERT_EQ(cache.lookup(key(m), {}).outcome, FrameCache::Outcome::Lead);
    (void)cache.complete(key(m), std::move(f), true);
}

TEST(FrameKeyTest, TheViewKeyIsTheStateWithoutTheCamera) {
    const RenderMessage base = message();
    EXPECT_EQ(viewKeyOf(key(orbited(3.0f))), viewKeyOf(key(base)));
    EXPECT_NE(key(orbited(3.0f)), key(base));
    RenderMessage framing = base;
    framing.camera.reset(); // the framing camera: a camera like any other here
    EXPECT_EQ(viewKeyOf(key(framing)), viewKeyOf(key(base)));
    RenderMessage other = base;
    other.params = {{"membrane.visible", false}};
    EXPECT_NE(viewKeyOf(key(other)), viewKeyOf(key(base)));
    other = base;
    other.width = 320;
    EXPECT_NE(viewKeyOf(key(other)), viewKeyOf(key(base)));
    EXPECT_EQ(viewKeyOf(""), "");
}

// An orbit about z moves the message's eye, 21.8 degrees above the target's
// plane, through this angle per degree of azimuth.
const double ELEVATED = std::cos(std::atan(12.0 / 30.0));

TEST(FrameCacheTest, TheNearestFrameOfTheSameStateWithinTheToleranceIsFound) {
    FrameCache cache(1 << 20);
    keep(cache, message(), warpable(*message().camera));
    keep(cache, orbited(4.0f), warpable(*orbited(4.0f).camera));
    // A frame without depth is never a source.
    keep(cache, orbited(1.5f), frame(100));

    const auto near = cache.nearest(key(orbited(1.0f)), *orbited(1.0f).camera, 3.0, 0.1);
    ASSERT_TRUE(near.has_value());
    EXPECT_NEAR(near->offset.degrees, 1.0 * ELEVATED, 1e-3);
    EXPECT_NEAR(near->frame.warp->camera.eye.x, message().camera->eye.x, 1e-6);
    const auto nearer = cache.nearest(key(orbited(3.0f)), *orbited(3.0f).camera, 3.0, 0.1);
    ASSERT_TRUE(nearer.has_value());
    EXPECT_NEAR(nearer->offset.degrees, 1.0 * ELEVATED, 1e-3); // the 4-degree one
    // Beyond the tolerance, or another state: nothing.
    EXPECT_FALSE(cache.nearest(key(orbited(9.0f)), *orbited(9.0f).camera, 3.0, 0.1));
    RenderMessage other = orbited(1.0f);
    other.params = {{"membrane.visible", false}};
    EXPECT_FALSE(cache.nearest(key(other), *other.camera, 3.0, 0.1));
    // Another field of view is never re-projected.
    RenderMessage wider = orbited(1.0f);
    wider.camera->fovDeg = 50.0f;
    EXPECT_FALSE(cache.nearest(key(wider), *wider.camera, 3.0, 0.1));
}

TEST(FrameCacheTest, ANearDuplicateOfAKeptSourceIsKeptWithoutItsDepth) {
    FrameCache cache(1 << 20, {0.25, 0.01});
    keep(cache, message(), warpable(*message().camera));
    keep(cache, orbited(0.1f), warpable(*orbited(0.1f).camera));
    keep(cache, orbited(1.0f), warpable(*orbited(1.0f).camera));
    const FrameCacheStats stats = cache.stats();
    EXPECT_EQ(stats.entries, 3u);
    EXPECT_EQ(stats.nearDuplicates, 1u);
    // Its JPEG and key only, without the depth.
    const std::size_t depth = 8 * 2 + sizeof(WarpSource);
    EXPECT_EQ(stats.bytes, 3 * 100 + key(message()).size() + key(orbited(0.1f)).size() +
                               key(orbited(1.0f)).size() + 2 * depth);
    // An exact repeat of the duplicate is a hit; as a source for a camera
    // nearer it than the first, the first serves.
    const FrameCache::Lookup again = cache.lookup(key(orbited(0.1f)), {});
    EXPECT_EQ(again.outcome, FrameCache::Outcome::Hit);
    EXPECT_EQ(again.frame.warp, nullptr);
    const auto near = cache.nearest(key(orbited(0.12f)), *orbited(0.12f).camera, 0.5, 0.01);
    ASSERT_TRUE(near.has_value());
    EXPECT_NEAR(near->offset.degrees, 0.12 * ELEVATED, 2e-3); // float eyes
}

TEST(FrameCacheTest, AFrameThatFitsOnlyWithoutItsDepthIsKeptWithout) {
    const std::size_t jpegOnly = 100 + key(message()).size();
    FrameCache cache(jpegOnly + 4); // the depth's 16 bytes do not fit
    keep(cache, message(), warpable(*message().camera));
    const FrameCache::Lookup found = cache.lookup(key(message()), {});
    EXPECT_EQ(found.outcome, FrameCache::Outcome::Hit);
    EXPECT_EQ(found.frame.warp, nullptr);
    EXPECT_FALSE(cache.nearest(key(orbited(0.5f)), *orbited(0.5f).camera, 3.0, 0.1));
}

TEST(FrameCacheTest, EvictedAndInvalidatedFramesAreNoSourceAnyMore) {
    // Room for two frames of 100 bytes with their depth and keys.
    const std::size_t one = 100 + key(message()).size() + 8 * 2 + sizeof(WarpSource);
    FrameCache cache(2 * one + one / 2);
    keep(cache, message(), warpable(*message().camera));
    keep(cache, orbited(2.0f), warpable(*orbited(2.0f).camera));
    keep(cache, orbited(4.0f), warpable(*orbited(4.0f).camera)); // evicts the first
    EXPECT_EQ(cache.stats().evictions, 1u);
    const auto near = cache.nearest(key(orbited(0.5f)), *orbited(0.5f).camera, 3.0, 0.1);
    ASSERT_TRUE(near.has_value());
    EXPECT_NEAR(near->offset.degrees, 1.5 * ELEVATED, 1e-3); // the 2-degree one, not the evicted
    cache.invalidate();
    EXPECT_FALSE(cache.nearest(key(orbited(2.0f), 2), *orbited(2.0f).camera, 3.0, 0.1));
}

} // namespace
} // namespace marion::server
