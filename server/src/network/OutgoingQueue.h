#pragma once
// A connection's answers waiting to be written, in order, within a budget
// of unsent bytes (a client that does not read is closed, not buffered
// without end), and the token bucket that limits its renders per second.
// Plain data on the connection's strand: no network, no locks.

#include "FrameCache.h"

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>

namespace marion::server {

class OutgoingQueue {
public:
    struct Message {
        bool binary = false;
        std::string text;
        SharedJpeg bytes;
        // A tour frame's header (the JPEG follows): a newer tour frame
        // replaces both while they wait.
        bool tourFrame = false;
        [[nodiscard]] std::size_t size() const { return binary ? bytes->size() : text.size(); }
    };

    explicit OutgoingQueue(std::size_t maxBytes)
        : mMaxBytes(maxBytes) {}

    // Appends `message`; false (and nothing queued) when it would take the
    // unsent bytes over the budget.
    [[nodiscard]] bool push(Message message);
    enum class TourPush : std::uint8_t { Replaced, Queued, OverBudget };
    // A tour frame for a viewer (its header, then the JPEG): replaces the
    // unsent one when one waits behind the first `inFlight` messages (being
    // written), so a slow viewer skips frames instead of queueing them;
    // else queues both. Within the budget like push().
    [[nodiscard]] TourPush pushTourFrame(std::string header, SharedJpeg jpeg, std::size_t inFlight);
    // Whether a tour frame waits unsent behind the first `inFlight`
    // messages: the one pushTourFrame() would replace.
    [[nodiscard]] bool hasUnsentTourFrame(std::size_t inFlight) const;

    [[nodiscard]] bool empty() const noexcept { return mMessages.empty(); }
    [[nodiscard]] std::size_t size() const noexcept { return mMessages.size(); }
    [[nodiscard]] std::size_t bytes() const noexcept { return mBytes; }
    [[nodiscard]] std::size_t maxBytes() const noexcept { return mMaxBytes; }
    [[nodiscard]] const Message& front() const { return mMessages.front(); }
    void pop();

private:
    std::size_t mMaxBytes;
    std::size_t mBytes = 0;
    std::deque<Message> mMessages;
};

// Renders per second with a burst of one second's worth: full at first,
// refilled continuously.
class RenderRateLimit {
public:
    using Clock = std::chrono::steady_clock;
    RenderRateLimit(double perSecond, Clock::time_point now)
        : mRate(perSecond)
        , mTokens(perSecond)
        , mTime(now) {}
    // Takes a token at `now` when one is there.
    [[nodiscard]] bool take(Clock::time_point now);

private:
    double mRate;
    double mTokens;
    Clock::time_point mTime;
};

} // namespace marion::server
