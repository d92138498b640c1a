#pragma once
// The graceful stop (docs/operations.md), as a sequence of two phases on
// the server's io_context: first the queued work finishes (the workers go
// idle, or the drain timeout passes) and the workers stop, answering what
// still waits with shutting_down; then every WebSocket closes with 1001
// once its answers are written, and the io_context stops when all are
// closed (or a few seconds later).

#include <boost/asio/steady_timer.hpp>

#include <chrono>
#include <functional>
#include <memory>

namespace marion::server {

struct ServerState;

class ShutdownSequence : public std::enable_shared_from_this<ShutdownSequence> {
public:
    // `loading`: the dataset is still being processed (the first phase
    // waits for it too, within the timeout).
    ShutdownSequence(ServerState& state, std::chrono::steady_clock::duration drainTimeout,
                     std::function<bool()> loading);
    // Starts the first phase; the sequence keeps itself alive until the
    // io_context stops.
    void start();

private:
    enum class Phase { FinishingWork, ClosingSessions };
    void step();
    void again();

    ServerState& mState;
    std::function<bool()> mLoading;
    boost::asio::steady_timer mTimer;
    Phase mPhase = Phase::FinishingWork;
    std::chrono::steady_clock::time_point mWorkDeadline;
    std::chrono::steady_clock::time_point mCloseDeadline{};
};

} // namespace marion::server
