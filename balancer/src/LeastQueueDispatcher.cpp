#include <marion/balancer/LeastQueueDispatcher.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>

namespace marion::balancer {
namespace {
// The balancer has no dependency on the pipeline, so it carries its own
// contract check rather than pipeline's MARION_ASSERT.
void require(bool condition, const char* message) {
    if (!condition) {
        std::fprintf(stderr, "contract violated: %s\n", message);
        std::abort();
    }
}
} // namespace

LeastQueueDispatcher::LeastQueueDispatcher(std::size_t workers)
    : mLoads(workers, 0) {
    require(workers >= 1, "LeastQueueDispatcher::LeastQueueDispatcher(): no workers");
}

std::size_t LeastQueueDispatcher::assign() {
    const std::lock_guard lock(mMutex);
    // min_element returns the first minimum: ties go to the lowest index.
    const auto chosen = std::min_element(mLoads.begin(), mLoads.end());
    ++*chosen;
    return static_cast<std::size_t>(chosen - mLoads.begin());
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
