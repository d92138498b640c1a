#pragma once
// The frame cache (paper §7, the announcement peak): JPEGs of frames already
// rendered, kept in an LRU bounded in bytes and keyed by the full render
// state, so a view many clients ask for is rendered once. A render whose
// state is being rendered for another connection right now waits for that
// render instead of starting its own (single flight): 500 clients opening the
// same first view cost one render, not 500.
//
// Keys hold everything that decides the pixels: the cache generation (bumped
// by every data, scene or shader change), the size, the quality preset and
// JPEG quality, the camera quantised to 1e-5 of the cell's size, and every
// parameter after defaults (ParameterSet::canonical()). Thread-safe.
//
// For reprojection (paper §7: "whenever a similar image is requested, the
// respective image is taken from the cache, transformed in image-space so
// that it fits the request"), a frame may carry its depth and camera
// (WarpSource); the cache then finds, for a state it lacks, the frame of
// the same state but for the camera (its view key) whose camera is nearest.
// A frame that is a near duplicate of a source it holds is kept without its
// depth: an exact repeat is still a hit, but only the first is a source.

#include "Protocol.h"

#include <marion/composite/Reprojection.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

namespace marion::server {

class RenderMailbox;

// A JPEG shared by the cache, the connections it goes to and tour viewers.
using SharedJpeg = std::shared_ptr<const std::vector<std::uint8_t>>;

// What re-projecting a cached frame takes besides its JPEG.
struct WarpSource {
    Camera camera;                    // the frame was rendered with (the framing one too)
    Extent depthSize;                 // a preset's frames have smaller depth
    std::vector<std::uint16_t> depth; // DepthCode per pixel, bottom-up rows
};

struct CachedFrame {
    FrameInfo info; // of the render that made it
    SharedJpeg jpeg;
    std::shared_ptr<const WarpSource> warp; // null: the frame cannot be re-projected
};

// A cached frame of the same state but for the camera, and how far its
// camera is from the one asked for.
struct NearFrame {
    CachedFrame frame;
    CameraOffset offset;
};

// Frames that cameras this close share: the cache keeps the first of them.
struct NearDuplicate {
    double degrees = 0.0; // 0 and 0: every frame is kept
    double dolly = 0.0;
};

// A render that waits for the same state rendered for another connection.
struct FrameWaiter {
    std::shared_ptr<RenderMailbox> mailbox;
    RenderMessage message; // to answer with its id, or to render if the leader's fails
    std::chrono::steady_clock::time_point received;
    std::uint64_t submission = 0; // its mailbox's count of renders when it joined
};

struct FrameCacheStats {
    std::size_t capacityBytes = 0;
    std::size_t bytes = 0;
    std::size_t entries = 0;
    std::size_t inFlight = 0; // states being rendered that others may join
    std::uint64_t hits = 0;
    std::uint64_t shared = 0; // renders answered by another's render in flight
    std::uint64_t misses = 0;
    std::uint64_t evictions = 0;
    std::uint64_t generation = 0;
    std::uint64_t nearDuplicates = 0; // frames kept without depth: a source that near was
};

class FrameCache {
public:
    // `capacityBytes` 0: nothing is kept, but renders in flight are still
    // shared. A frame (with a WarpSource) within `duplicate` of one of the
    // same view key is kept without it, as is one that would not fit with it.
    explicit FrameCache(std::size_t capacityBytes, NearDuplicate duplicate = {});

    enum class Outcome : std::uint8_t {
        Hit,    // `frame` is the answer
        Joined, // the waiter is answered when the render in flight is done
        Lead,   // nobody renders this state: the caller renders it
    };
    struct Lookup {
        Outcome outcome = Outcome::Lead;
        CachedFrame frame;
    };
    // Under one lock: the cached frame of `key`, or the waiter joins the
    // render of `key` in flight, or the caller leads it.
    [[nodiscard]] Lookup lookup(const std::string& key, FrameWaiter waiter);
    // Of the frames kept with a WarpSource under the view key of `key`, the
    // one whose camera is nearest `camera` (in degrees, then dolly) within
    // `maxDegrees` and `maxDolly`; marks it recently used.
    [[nodiscard]] std::optional<NearFrame> nearest(const std::string& key, const Camera& camera,
                                                   double maxDegrees, double maxDolly);
    // The leader's frame: kept when `keep` (the worker rendered exactly the
    // state of the key's generation) and the waiters returned to answer.
    [[nodiscard]] std::vector<FrameWaiter> complete(const std::string& key, CachedFrame frame,
                                                    bool keep);
    // Whether a waiter has joined the render of `key` in flight.
    [[nodiscard]] bool waited(const std::string& key) const;
    // The leader's render will not come (replaced, failed, client gone): its
    // waiters, to answer or re-submit.
    [[nodiscard]] std::vector<FrameWaiter> abandon(const std::string& key);
    // `mailbox` no longer waits for `key` (its connection sent a newer
    // render): the id it waited with, or nothing when it was answered
    // meanwhile.
    [[nodiscard]] std::optional<std::uint64_t> leave(const std::string& key,
                                                     const RenderMailbox* mailbox);
    // Drops every frame and starts a new generation (data, scene or shader
    // change); renders in flight finish for those who wait, but are not kept.
    void invalidate();
    [[nodiscard]] std::uint64_t generation() const;
    [[nodiscard]] FrameCacheStats stats() const;

private:
    struct Entry {
        std::string key;
        std::string viewKey; // empty: no WarpSource
        CachedFrame frame;
        std::size_t bytes = 0;
    };
    void evictToFit(std::size_t incoming);
    void forget(const Entry& entry);

    mutable std::mutex mMutex;
    std::size_t mCapacity;
    std::size_t mBytes = 0;
    std::list<Entry> mLru; // most recently used first
    std::unordered_map<std::string, std::list<Entry>::iterator> mIndex;
    std::unordered_map<std::string, std::vector<FrameWaiter>> mInFlight;
    // The entries with a WarpSource, by view key.
    std::unordered_map<std::string, std::vector<std::list<Entry>::iterator>> mViews;
    NearDuplicate mDuplicate;
    std::uint64_t mNearDuplicates = 0;
    std::uint64_t mGeneration = 1;
    std::uint64_t mHits = 0;
    std::uint64_t mShared = 0;
    std::uint64_t mMisses = 0;
    std::uint64_t mEvictions = 0;
};

// A key's state without its camera: what frames that may be re-projected
// into one another share. Empty for an empty key.
[[nodiscard]] std::string viewKeyOf(const std::string& key);

// The key of a render's full state (see above), or empty when the message
// cannot be resolved against `schema` (the render fails the same way).
[[nodiscard]] std::string frameKey(const RenderMessage& message,
                                   const std::shared_ptr<const ParameterSchema>& schema,
                                   float cellSize, int defaultQuality, std::uint64_t generation);

} // namespace marion::server
