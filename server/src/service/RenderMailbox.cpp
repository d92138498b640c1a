#include "RenderMailbox.h"
#include "SingleFlight.h"

namespace marion::server {

SubmitResult RenderMailbox::submit(RenderJob job, const Route& route,
                                   std::optional<std::uint64_t> rejoining) {
    const std::uint64_t id = job.message.id;
    std::string abandoned;
    SubmitResult result = [&]() -> SubmitResult {
        const std::lock_guard lock(mMutex);
        if (rejoining && *rejoining != mSubmissions) {
            // The connection sent a newer render after this one joined (and
            // after its leader's waiters were taken, or leave() would have
            // answered it): the newer one stands; queueing this one would
            // replace it.
            SubmitResult superseded;
            superseded.supersededBy = mLatestId;
            return superseded;
        }
        const std::uint64_t submission = rejoining ? *rejoining : ++mSubmissions;
        mLatestId = id;
        // A newer render replaces the one this connection waits for, its own
        // or another's in flight. (When the render it joined has just ended,
        // leave() finds nothing: SingleFlight::complete or abandon answers it.)
        std::optional<std::uint64_t> replaced;
        if (!mJoinedKey.empty()) {
            replaced = route.flight->leave(mJoinedKey, this);
            mJoinedKey.clear();
        }
        if (!route.key.empty()) {
            FrameCache::Lookup found = route.flight->lookup(
                route.key, {shared_from_this(), job.message, job.received, submission});
            if (found.outcome != FrameCache::Outcome::Lead) {
                dropWaiting(replaced, abandoned);
                if (found.outcome == FrameCache::Outcome::Joined) {
                    mJoinedKey = route.key;
                    mJoinedId = id;
                    return {true, replaced, std::nullopt, std::nullopt};
                }
                return {true, replaced, std::nullopt, std::move(found.frame)};
            }
            job.cacheKey = route.key;
        }
        if (mQueued) {
            // Still in a worker's queue (its render may have been dropped for
            // a cached one): the new render takes its place and ticket.
            dropWaiting(replaced, abandoned);
            mWaiting = std::move(job);
            mTicket = route.queues.replace(mTicket, route.shape, shared_from_this());
            mShape = route.shape;
            SubmitResult queued{true, replaced, std::nullopt, std::nullopt};
            queued.queued = mTicket;
            return queued;
        }
        const std::optional<balancer::Dispatcher::Ticket> ticket =
            route.queues.push(shared_from_this(), route.shape);
        if (!ticket) {
            abandoned = job.cacheKey;
            return {false, replaced,
                    ProtocolError{id, ErrorCode::Overloaded, route.queues.whyFull()}, std::nullopt};
        }
        mWaiting = std::move(job);
        mQueued = true;
        mTicket = *ticket;
        mShape = route.shape;
        SubmitResult queued{true, replaced, std::nullopt, std::nullopt};
        queued.queued = mTicket;
        return queued;
    }();
    if (!abandoned.empty()) {
        route.flight->abandon(abandoned, result.error);
    }
    return result;
}

void RenderMailbox::dropWaiting(std::optional<std::uint64_t>& replaced, std::string& abandoned) {
    if (mWaiting) {
        replaced = mWaiting->message.id;
        abandoned = std::move(mWaiting->cacheKey);
        // Still in a worker's queue: the worker finds it empty and lets its
        // ticket go.
        mWaiting.reset();
    }
}

RenderMailbox::Taken RenderMailbox::take() {
    const std::lock_guard lock(mMutex);
    Taken taken{std::move(mWaiting), mTicket, mShape, mSink.lock()};
    mWaiting.reset();
    mQueued = false;
    return taken;
}

RenderMailbox::Released RenderMailbox::release(const std::string& key, std::uint64_t id) {
    const std::lock_guard lock(mMutex);
    Released released{mSink.lock(), std::nullopt};
    if (mJoinedKey == key && mJoinedId == id) {
        mJoinedKey.clear();
    } else {
        released.supersededBy = mLatestId;
    }
    return released;
}

bool RenderMailbox::sendProvisional(std::uint64_t id, std::string header, SharedJpeg jpeg) {
    const std::lock_guard lock(mMutex);
    if (!mWaiting || mWaiting->message.id != id) {
        return false;
    }
    const std::shared_ptr<FrameSink> sink = mSink.lock();
    if (!sink) {
        return false;
    }
    // FrameSink::sendFrame hands the messages to the connection's executor
    // and takes no lock of ours: safe under this one.
    sink->sendFrame(std::move(header), std::move(jpeg));
    return true;
}

bool RenderMailbox::waiting(std::uint64_t id) {
    const std::lock_guard lock(mMutex);
    return mWaiting && mWaiting->message.id == id;
}

} // namespace marion::server
