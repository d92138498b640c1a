#include "ServerState.h"
#include "ShutdownSequence.h"
#include "WebSocketSession.h"

namespace marion::server {
namespace {

// How often the phases look again, and how long the sessions get to close.
constexpr auto STEP = std::chrono::milliseconds(20);
constexpr auto CLOSE_TIMEOUT = std::chrono::seconds(6);

} // namespace

ShutdownSequence::ShutdownSequence(ServerState& state,
                                   std::chrono::steady_clock::duration drainTimeout,
                                   std::function<bool()> loading)
    : mState(state)
    , mLoading(std::move(loading))
    , mTimer(state.io)
    , mWorkDeadline(std::chrono::steady_clock::now() + drainTimeout) {}

void ShutdownSequence::start() {
    step();
}

void ShutdownSequence::again() {
    mTimer.expires_after(STEP);
    mTimer.async_wait([self = shared_from_this()](boost::beast::error_code error) {
        if (!error) {
            self->step();
        }
    });
}

void ShutdownSequence::step() {
    const auto now = std::chrono::steady_clock::now();
    if (mPhase == Phase::FinishingWork) {
        const auto service = mState.service();
        const bool busy = service ? !service->idle() : mLoading();
        if (busy && now < mWorkDeadline) {
            again();
            return;
        }
        if (service) {
            service->stop(); // answers what is still waiting with shutting_down
        }
        for (const auto& session : mState.sessions()) {
            session->shutdown();
        }
        mPhase = Phase::ClosingSessions;
        mCloseDeadline = now + CLOSE_TIMEOUT;
    }
    if (mState.sessionCount() > 0 && now < mCloseDeadline) {
        again();
        return;
    }
    mState.io.stop();
}

} // namespace marion::server
