#include "Metrics.h"
#include "SingleFlight.h"

namespace marion::server {

SingleFlight::SingleFlight(std::size_t capacityBytes, int defaultQuality, Metrics& metrics,
                           Resubmit resubmit, NearDuplicate duplicate)
    : mCache(capacityBytes, duplicate)
    , mDefaultQuality(defaultQuality)
    , mMetrics(metrics)
    , mResubmit(std::move(resubmit)) {}

std::string SingleFlight::keyOf(const RenderMessage& message,
                                const std::shared_ptr<const ParameterSchema>& schema,
                                float cellSize) const {
    return frameKey(message, schema, cellSize, mDefaultQuality, mCache.generation());
}

FrameCache::Lookup SingleFlight::lookup(const std::string& key, FrameWaiter waiter) {
    const std::uint64_t id = waiter.message.id;
    FrameCache::Lookup found = mCache.lookup(key, std::move(waiter));
    if (found.outcome == FrameCache::Outcome::Hit) {
        FrameInfo& info = found.frame.info;
        info.id = id;
        info.queueMs = 0.0;
        info.renderMs = 0.0;
        info.encodeMs = 0.0;
        info.estimateMs.reset();
        info.cache = FrameSource::Hit;
    }
    return found;
}

std::optional<std::uint64_t> SingleFlight::leave(const std::string& key,
                                                 const RenderMailbox* mailbox) {
    return mCache.leave(key, mailbox);
}

std::optional<NearFrame> SingleFlight::nearest(const std::string& key, const Camera& camera,
                                               double maxDegrees, double maxDolly) {
    return mCache.nearest(key, camera, maxDegrees, maxDolly);
}

void SingleFlight::complete(const std::string& key, const FrameInfo& frame, const SharedJpeg& jpeg,
                            std::shared_ptr<const WarpSource> warp, bool keep) {
    const auto now = std::chrono::steady_clock::now();
    CachedFrame cached{frame, jpeg, std::move(warp)};
    cached.info.cache = FrameSource::Uncached;
    for (const FrameWaiter& waiter : mCache.complete(key, cached, keep)) {
        // A newer render of the connection that came meanwhile found nothing
        // to leave: this frame is its waiter's answer all the same.
        if (const std::shared_ptr<FrameSink> sink =
                waiter.mailbox->release(key, waiter.message.id).sink) {
            FrameInfo info = frame;
            info.id = waiter.message.id;
            info.queueMs = std::chrono::duration<double, std::milli>(now - waiter.received).count();
            info.estimateMs.reset();
            info.cache = FrameSource::Shared;
            sink->sendFrame(frameJson(info), jpeg);
        }
    }
}

bool SingleFlight::waited(const std::string& key) const {
    return mCache.waited(key);
}

void SingleFlight::abandon(const std::string& key, const std::optional<ProtocolError>& error) {
    for (const FrameWaiter& waiter : mCache.abandon(key)) {
        const RenderMailbox::Released released = waiter.mailbox->release(key, waiter.message.id);
        const std::shared_ptr<FrameSink>& sink = released.sink;
        if (!sink) {
            continue;
        }
        if (released.supersededBy) {
            // The connection sent a newer render after this list was taken,
            // so its leave() found nothing to answer: the answer is this
            // render's, here (found by the soak under TSan).
            mMetrics.dropped.fetch_add(1);
            sink->sendText(droppedJson(waiter.message.id, *released.supersededBy));
            continue;
        }
        if (error) {
            ProtocolError mine = *error;
            mine.id = waiter.message.id;
            sink->sendText(errorJson(mine));
            continue;
        }
        // The leader went without an answer for the others: the first of
        // them leads now, the rest join it, each only while it is still its
        // connection's latest render (a newer one may have come since
        // release() let the mailbox go).
        SubmitResult again =
            mResubmit(waiter.mailbox, {waiter.message, waiter.received, {}}, waiter.submission);
        if (again.replaced) {
            sink->sendText(droppedJson(*again.replaced, waiter.message.id));
        }
        if (again.supersededBy) {
            mMetrics.dropped.fetch_add(1);
            sink->sendText(droppedJson(waiter.message.id, *again.supersededBy));
        } else if (again.cached) {
            sink->sendFrame(frameJson(again.cached->info), again.cached->jpeg);
        } else if (again.error) {
            mMetrics.countError(again.error->code);
            sink->sendText(errorJson(*again.error));
        }
    }
}

void SingleFlight::invalidate() {
    mCache.invalidate();
}

FrameCacheStats SingleFlight::stats() const {
    return mCache.stats();
}

} // namespace marion::server
