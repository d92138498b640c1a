#pragma once
// Dispatch by queue length: each request goes to the worker with the fewest
// requests queued or in flight, the lowest index on ties. The server's
// dispatcher until the cost-table balancer replaces queue lengths with
// estimated render times. Thread-safe.

#include <cstddef>
#include <mutex>
#include <optional>
#include <vector>

namespace marion::balancer {

class LeastQueueDispatcher {
public:
    // Balances over `workers` workers (at least 1).
    explicit LeastQueueDispatcher(std::size_t workers);

    // Picks the least-loaded worker and counts one more request on it.
    [[nodiscard]] std::size_t assign();
    // The same, unless every worker already has `maxLoad` requests or more:
    // then nothing is counted and the result is empty (the server answers
    // "overloaded").
    [[nodiscard]] std::optional<std::size_t> assignBelow(std::size_t maxLoad);
    // Takes `worker` out of the choice for good (it failed to start). When
    // every worker is excluded, assign() still picks among them.
    void exclude(std::size_t worker);
    // Counts one request on `worker` as done; aborts if it had none.
    void complete(std::size_t worker);
    // Requests queued or in flight on `worker`.
    [[nodiscard]] std::size_t load(std::size_t worker) const;
    [[nodiscard]] std::size_t workerCount() const noexcept { return mLoads.size(); }

private:
    mutable std::mutex mMutex;
    std::vector<std::size_t> mLoads;
    std::vector<bool> mExcluded;

    // The least-loaded worker not excluded; mMutex held.
    [[nodiscard]] std::size_t leastLoaded() const;
};

} // namespace marion::balancer
