#include "Require.h"

#include <marion/balancer/LeastQueueDispatcher.h>

#include <algorithm>

namespace marion::balancer {

LeastQueueDispatcher::LeastQueueDispatcher(std::size_t workers)
    : mLoads(workers, 0)
    , mExcluded(workers, false) {
    require(workers >= 1, "LeastQueueDispatcher::LeastQueueDispatcher(): no workers");
}

std::size_t LeastQueueDispatcher::leastLoaded() const {
    const bool allExcluded =
        std::all_of(mExcluded.begin(), mExcluded.end(), [](bool e) { return e; });
    std::size_t chosen = mLoads.size();
    for (std::size_t i = 0; i < mLoads.size(); ++i) {
        // Strictly less: ties go to the lowest index.
        if ((allExcluded || !mExcluded[i]) &&
            (chosen == mLoads.size() || mLoads[i] < mLoads[chosen])) {
            chosen = i;
        }
    }
    return chosen;
}

std::size_t LeastQueueDispatcher::assign() {
    const std::lock_guard lock(mMutex);
    const std::size_t chosen = leastLoaded();
    ++mLoads[chosen];
    return chosen;
}

std::optional<std::size_t> LeastQueueDispatcher::assignBelow(std::size_t maxLoad) {
    const std::lock_guard lock(mMutex);
    const std::size_t chosen = leastLoaded();
    if (mLoads[chosen] >= maxLoad) {
        return std::nullopt;
    }
    ++mLoads[chosen];
    return chosen;
}

void LeastQueueDispatcher::exclude(std::size_t worker) {
    const std::lock_guard lock(mMutex);
    require(worker < mLoads.size(), "LeastQueueDispatcher::exclude(): no such worker");
    mExcluded[worker] = true;
}

void LeastQueueDispatcher::complete(std::size_t worker) {
    const std::lock_guard lock(mMutex);
    require(worker < mLoads.size(), "LeastQueueDispatcher::complete(): no such worker");
    require(mLoads[worker] > 0, "LeastQueueDispatcher::complete(): worker had no requests");
    --mLoads[worker];
}

std::size_t LeastQueueDispatcher::load(std::size_t worker) const {
    const std::lock_guard lock(mMutex);
    require(worker < mLoads.size(), "LeastQueueDispatcher::load(): no such worker");
    return mLoads[worker];
}

} // namespace marion::balancer
