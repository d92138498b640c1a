#pragma once
// Renders shared between connections (paper §7, the announcement peak): the
// frame cache answers a state rendered before, and a render of a state
// another connection's render is computing right now waits for that one
// (single flight). The leader's frame goes to every waiter; a leader that
// fails hands them its error, and one that never renders (replaced, client
// gone) queues them again, the first to lead anew. Thread-safe.

#include "FrameCache.h"
#include "RenderMailbox.h"

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

namespace marion::server {

class Metrics;

class SingleFlight {
public:
    // Places a waiter again whose leader went without an answer, as
    // RenderService::submit does, while it is still its connection's latest
    // render (`submission`: RenderMailbox::submit's `rejoining`).
    using Resubmit = std::function<SubmitResult(const std::shared_ptr<RenderMailbox>& mailbox,
                                                RenderJob job, std::uint64_t submission)>;

    // `capacityBytes` as FrameCache's; `defaultQuality`: the JPEG quality of
    // a render that names none (part of the key).
    // `duplicate`: frames with a WarpSource this near one kept are not kept.
    SingleFlight(std::size_t capacityBytes, int defaultQuality, Metrics& metrics, Resubmit resubmit,
                 NearDuplicate duplicate = {});

    // The key of `message`'s full state in the current generation, or empty
    // when it cannot be resolved against `schema` (frameKey).
    [[nodiscard]] std::string keyOf(const RenderMessage& message,
                                    const std::shared_ptr<const ParameterSchema>& schema,
                                    float cellSize) const;
    // The cached frame of `key` with `waiter`'s id and "cache":"hit", or
    // `waiter` joins the render of `key` in flight, or the caller leads it.
    [[nodiscard]] FrameCache::Lookup lookup(const std::string& key, FrameWaiter waiter);
    // `mailbox` no longer waits for `key`: the id it waited with, or nothing
    // when its render was answered meanwhile.
    [[nodiscard]] std::optional<std::uint64_t> leave(const std::string& key,
                                                     const RenderMailbox* mailbox);
    // The leader of `key` rendered `frame`: every waiter gets it under its
    // own id ("cache":"shared"); kept when `keep` (no swap was pending),
    // with what re-projecting it takes when `warp` is not null.
    void complete(const std::string& key, const FrameInfo& frame, const SharedJpeg& jpeg,
                  std::shared_ptr<const WarpSource> warp, bool keep);
    // The cached frame of `key`'s state but for the camera nearest `camera`,
    // within `maxDegrees` and `maxDolly` (FrameCache::nearest).
    [[nodiscard]] std::optional<NearFrame> nearest(const std::string& key, const Camera& camera,
                                                   double maxDegrees, double maxDolly);
    // Whether a connection waits for the render of `key` in flight.
    [[nodiscard]] bool waited(const std::string& key) const;
    // The leader of `key` will not answer its waiters: each gets `error`
    // under its own id, or without one is placed again (Resubmit).
    void abandon(const std::string& key, const std::optional<ProtocolError>& error);
    // Drops every cached frame (data, scene or shaders changed); renders in
    // flight still answer their waiters but are not kept.
    void invalidate();
    [[nodiscard]] FrameCacheStats stats() const;

private:
    FrameCache mCache;
    const int mDefaultQuality;
    Metrics& mMetrics;
    const Resubmit mResubmit;
};

} // namespace marion::server
