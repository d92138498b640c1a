#pragma once
// One connection's place in the render queues (paper §5.4.2): at most one
// render waiting, its own in a worker's queue or another connection's in
// flight (the frame cache's single flight). A newer render replaces it, so a
// client dragging the camera gets the newest view, not a backlog.

#include "FrameCache.h"
#include "Protocol.h"

#include <marion/balancer/Dispatcher.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

namespace marion::server {

class SingleFlight;
class VideoStream;

// Where a worker's answers go (a WebSocket session). Called from worker
// threads; implementations hand the messages to their own executor.
class FrameSink {
public:
    virtual ~FrameSink() = default;
    // A "frame" text message and the JPEG that must follow it at once.
    virtual void sendFrame(std::string header, SharedJpeg jpeg) = 0;
    // The same for the next access unit of the connection's H.264 stream.
    virtual void sendVideoFrame(std::string header, SharedJpeg unit) {
        sendFrame(std::move(header), std::move(unit));
    }
    // A JPEG frame of a connection that presents a guided tour, with the
    // same frame as the next unit of its tour's H.264 stream
    // (tourVideoStream()), for the tour's H.264 viewers.
    struct TourUnit {
        std::string header; // the unit's "frame" message
        SharedJpeg bytes;
        bool keyframe = false;
    };
    virtual void sendPresentedFrame(std::string header, SharedJpeg jpeg, TourUnit /*unit*/) {
        sendFrame(std::move(header), std::move(jpeg));
    }
    // An "error" (or other text) answer.
    virtual void sendText(std::string message) = 0;
    // The connection's H.264 stream, for frames whose codec is H.264; null
    // when it takes JPEG only. From any thread.
    [[nodiscard]] virtual std::shared_ptr<VideoStream> videoStream() { return nullptr; }
    // The H.264 stream of the tour this connection presents, when the tour
    // has H.264 viewers; null otherwise. From any thread.
    [[nodiscard]] virtual std::shared_ptr<VideoStream> tourVideoStream() { return nullptr; }
};

struct RenderJob {
    RenderMessage message;
    std::chrono::steady_clock::time_point received;
    // With the frame cache: the render state's key, when this job leads its
    // render (others with the same state wait for it).
    std::string cacheKey;
    // The deadline it was placed under (--deadline-ms), to count whether
    // its frame met it.
    std::optional<double> deadlineMs;
};

struct SubmitResult {
    bool accepted = false;
    std::optional<std::uint64_t> replaced; // the id answered "dropped"
    std::optional<ProtocolError> error;    // when not accepted
    // An exact hit of the frame cache: the answer, with this render's id and
    // "cache":"hit"; nothing was queued.
    std::optional<CachedFrame> cached;
    // A waiter not queued again because its connection sent a newer render
    // meanwhile: that render's id (this one is answered "dropped").
    std::optional<std::uint64_t> supersededBy;
    // Queued in a worker's queue (not joined to another's render): its
    // ticket, which says what waits ahead of it.
    std::optional<balancer::Dispatcher::Ticket> queued;
};

// The workers' queues as a mailbox uses them (RenderService: the dispatcher
// and its workers). Called under the mailbox's lock, so a worker cannot
// take the mailbox between the choice of ticket and the render it is for.
class RenderQueues {
public:
    virtual ~RenderQueues() = default;
    // Puts `mailbox` on the queue of the worker picked for a render of
    // `shape`: its ticket, or nothing when every worker is full.
    virtual std::optional<balancer::Dispatcher::Ticket>
    push(std::shared_ptr<RenderMailbox> mailbox, const balancer::RequestShape& shape) = 0;
    // The ticket of `mailbox`'s render still queued, for a newer one of
    // `shape`.
    virtual balancer::Dispatcher::Ticket replace(const balancer::Dispatcher::Ticket& ticket,
                                                 const balancer::RequestShape& shape,
                                                 const std::shared_ptr<RenderMailbox>& mailbox) = 0;
    // Why push() found no room, for the "overloaded" answer.
    [[nodiscard]] virtual std::string whyFull() const = 0;
};

class RenderMailbox : public std::enable_shared_from_this<RenderMailbox> {
public:
    explicit RenderMailbox(std::weak_ptr<FrameSink> sink)
        : mSink(std::move(sink)) {}

    // Where a render may go: the workers' queues and, with the frame cache,
    // the renders shared between connections.
    struct Route {
        RenderQueues& queues;
        balancer::RequestShape shape;
        SingleFlight* flight = nullptr; // null: no frame cache
        std::string key;                // the render state's (frameKey), or empty: not shared
    };
    // Places `job`: answered from the cache, joined to the same state's
    // render in flight, or queued on a worker, replacing what the connection
    // waited for. `rejoining`: a waiter whose leader went without an answer
    // (its submission), placed only while it is still the connection's
    // latest render. A render this mailbox led and now will not render
    // hands its waiters back (SingleFlight::abandon) after the lock is let
    // go. Must live in a shared_ptr.
    [[nodiscard]] SubmitResult submit(RenderJob job, const Route& route,
                                      std::optional<std::uint64_t> rejoining = std::nullopt);

    // What a worker takes from its queue: the waiting render (none when a
    // newer one was answered without it) with its ticket, and where the
    // answer goes (null: the client has gone). The mailbox leaves the queue.
    struct Taken {
        std::optional<RenderJob> job;
        balancer::Dispatcher::Ticket ticket;
        balancer::RequestShape shape;
        std::shared_ptr<FrameSink> sink;
    };
    [[nodiscard]] Taken take();

    // The render in flight this mailbox joined as render `id` of state `key`
    // is over. Where to answer it, and the connection's newer render when it
    // sent one after the waiters were taken (its leave() found nothing: this
    // render is answered "dropped" by the one who took them).
    struct Released {
        std::shared_ptr<FrameSink> sink;
        std::optional<std::uint64_t> supersededBy;
    };
    [[nodiscard]] Released release(const std::string& key, std::uint64_t id);

    // A provisional answer to render `id` (a reprojected frame), sent only
    // while that render still waits in a worker's queue, under the lock a
    // worker takes it with: so its exact frame, which can only be rendered
    // once taken, is sent after it. False, and nothing sent, when it was
    // taken or replaced meanwhile, or the client has gone.
    bool sendProvisional(std::uint64_t id, std::string header, SharedJpeg jpeg);
    // Whether render `id` still waits in a worker's queue.
    [[nodiscard]] bool waiting(std::uint64_t id);

private:
    // Drops the render waiting in a worker's queue, if any, into `replaced`;
    // its key into `abandoned` when others wait for it.
    void dropWaiting(std::optional<std::uint64_t>& replaced, std::string& abandoned);

    std::mutex mMutex;
    std::optional<RenderJob> mWaiting;
    bool mQueued = false;                 // the mailbox sits in a worker's queue
    balancer::Dispatcher::Ticket mTicket; // of the waiting render, while queued
    balancer::RequestShape mShape;
    const std::weak_ptr<FrameSink> mSink;
    // The key whose render in flight this connection waits for instead of
    // its own, or empty. Exclusive with mWaiting: a connection waits for one
    // render either way.
    std::string mJoinedKey;
    std::uint64_t mJoinedId = 0; // the render that joined it
    std::uint64_t mLatestId = 0; // the last render submitted on this connection
    // Renders this connection has sent (a waiter queued again is not one),
    // so a waiter knows whether a newer render came since it joined.
    std::uint64_t mSubmissions = 0;
};

} // namespace marion::server
