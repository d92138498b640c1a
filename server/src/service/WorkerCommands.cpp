#include "WorkerCommands.h"

#include <algorithm>
#include <iterator>
#include <utility>

namespace marion::server {

namespace {

template <typename Kind> bool holds(const Command& command) {
    return std::holds_alternative<Kind>(command);
}

template <typename Kind> std::deque<Command>::iterator findQueued(std::deque<Command>& lane) {
    return std::ranges::find_if(lane, holds<Kind>);
}

} // namespace

std::deque<Command>& CommandQueue::laneOf(const Command& command) {
    if (holds<command::Render>(command)) {
        return mRenders;
    }
    if (holds<command::Sample>(command)) {
        return mSamples;
    }
    if (holds<command::Warp>(command)) {
        return mWarps;
    }
    return mBoundaries;
}

bool CommandQueue::push(Command command) {
    {
        const std::lock_guard lock(mMutex);
        if (mClosed) {
            return false;
        }
        if (holds<command::ReloadShaders>(command)) {
            // The waiting reload, or the swap's new renderer, reads the files
            // as they are then.
            if (findQueued<command::SwapCell>(mBoundaries) != mBoundaries.end() ||
                findQueued<command::ReloadShaders>(mBoundaries) != mBoundaries.end()) {
                return true;
            }
        } else if (holds<command::SwapCell>(command)) {
            std::erase_if(mBoundaries, holds<command::ReloadShaders>);
            if (const auto swap = findQueued<command::SwapCell>(mBoundaries);
                swap != mBoundaries.end()) {
                *swap = std::move(command);
                return true;
            }
        }
        laneOf(command).push_back(std::move(command));
    }
    mWake.notify_one();
    return true;
}

std::optional<Command> CommandQueue::pop(const std::stop_token& stop) {
    std::unique_lock lock(mMutex);
    const bool any = mWake.wait(lock, stop, [&] {
        return !mBoundaries.empty() || !mWarps.empty() || !mSamples.empty() || !mRenders.empty();
    });
    if (!any || stop.stop_requested()) {
        return std::nullopt;
    }
    const bool warpsMayGo = mRenders.empty() || mWarpsInARow < WARPS_PER_RENDER;
    for (std::deque<Command>* lane : {&mBoundaries, &mWarps, &mSamples, &mRenders}) {
        if (lane->empty() || (lane == &mWarps && !warpsMayGo)) {
            continue;
        }
        if (lane == &mWarps) {
            ++mWarpsInARow;
        } else if (lane == &mRenders) {
            mWarpsInARow = 0;
        }
        Command command = std::move(lane->front());
        lane->pop_front();
        return command;
    }
    return std::nullopt; // not reached: a lane was not empty
}

bool CommandQueue::swapWaiting() const {
    const std::lock_guard lock(mMutex);
    return std::ranges::any_of(mBoundaries, [](const Command& queued) {
        if (const auto* finish = std::get_if<command::FinishScene>(&queued)) {
            return finish->commit;
        }
        return holds<command::SwapCell>(queued) || holds<command::ReloadShaders>(queued);
    });
}

std::vector<Command> CommandQueue::close() {
    const std::lock_guard lock(mMutex);
    mClosed = true;
    std::vector<Command> rest;
    for (std::deque<Command>* lane : {&mBoundaries, &mWarps, &mSamples, &mRenders}) {
        std::ranges::move(*lane, std::back_inserter(rest));
        lane->clear();
    }
    return rest;
}

void CommandQueue::release(PixelReadback::Ticket ticket) {
    {
        const std::lock_guard lock(mMutex);
        mReleased.push_back(ticket);
    }
    mWake.notify_one();
}

std::vector<PixelReadback::Ticket> CommandQueue::takeReleased(bool wait) {
    std::unique_lock lock(mMutex);
    if (wait) {
        mWake.wait(lock, [&] { return !mReleased.empty(); });
    }
    return std::exchange(mReleased, {});
}

} // namespace marion::server
