#pragma once
// Dispatch of render requests to workers (paper §5.4.2), by one of three
// policies for comparison:
//   cost         each worker's load is the sum of the cost-table estimates
//                of its queued requests plus what remains of the estimate of
//                the one in flight; a request goes to the least-loaded one
//   least-queue  the worker with the fewest requests queued or in flight
//   round-robin  the next worker in turn
// Ties go to the worker with fewer open requests, then to the lowest index.
// With the cost policy every completed request
// refines the table (CostTable::refine). Thread-safe.

#include <marion/balancer/CostTable.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace marion::balancer {

enum class Policy : std::uint8_t { Cost, LeastQueue, RoundRobin };

// "cost", "least-queue", "round-robin"; parsePolicy returns empty otherwise.
[[nodiscard]] const char* policyName(Policy policy) noexcept;
[[nodiscard]] std::optional<Policy> parsePolicy(std::string_view name) noexcept;

class Dispatcher {
public:
    // A monotonic clock in milliseconds (tests pass their own).
    using Clock = std::function<double()>;

    struct Ticket {
        std::uint64_t serial = 0;
        std::size_t worker = 0;
        double estimateMs = 0.0;
        // What was ahead of it on its worker when it was assigned (or
        // replaced): requests, and with the cost policy their estimated
        // work in ms (what remains of the one in flight), i.e. how long it
        // should wait before it starts.
        std::size_t ahead = 0;
        double waitMs = 0.0;
    };

    // The cost policy needs a table with `workers` workers before it can
    // estimate; until then it balances by queue length.
    Dispatcher(Policy policy, std::size_t workers, Clock clock = {});

    [[nodiscard]] Policy policy() const noexcept { return mPolicy; }
    [[nodiscard]] std::size_t workerCount() const noexcept { return mWorkers.size(); }

    // Installs (or swaps, after a reload) the cost table; queued estimates
    // keep the values they were given.
    void setTable(std::shared_ptr<CostTable> table);
    // The table in use. completed() refines its estimates under the
    // dispatcher's lock, so read only what that leaves alone (settings,
    // layers, model) from it; tableSnapshot() is a copy to read whole.
    [[nodiscard]] std::shared_ptr<const CostTable> table() const;
    [[nodiscard]] std::shared_ptr<const CostTable> tableSnapshot() const;

    // Picks a worker for `request` and counts it there, unless every worker
    // already has `maxQueued` requests or more (then empty: "overloaded").
    [[nodiscard]] std::optional<Ticket> assign(const RequestShape& request,
                                               std::size_t maxQueued = SIZE_MAX);
    // The ticket assign() would give now (serial 0), counting nothing: a
    // forecast of the wait and the estimate, to choose what to render.
    [[nodiscard]] std::optional<Ticket> forecast(const RequestShape& request,
                                                 std::size_t maxQueued = SIZE_MAX) const;
    // Counts work on `worker` that is not a render the table estimates (a
    // warp of a cached frame, reprojection) at `estimateMs`, so the waits
    // of what comes after it include it; started() and completed() as for
    // a render (completed() learns nothing from it). Not a request: it is
    // not in queued() and does not count against assign()'s maxQueued.
    [[nodiscard]] Ticket hold(std::size_t worker, double estimateMs);
    // The request of `ticket` was replaced by `request` before it started:
    // its estimate changes, its worker stays.
    Ticket replace(const Ticket& ticket, const RequestShape& request);
    // The worker began rendering it.
    void started(const Ticket& ticket);
    // It is done (or failed); with a measured time (>= 0) and the cost
    // policy, the table learns from it.
    void completed(const Ticket& ticket, const RequestShape& request, double measuredMs = -1.0);

    // Takes `worker` out of the choice (it died); its open tickets are
    // returned so the caller can re-queue or answer them.
    std::vector<Ticket> exclude(std::size_t worker);

    // The estimated work on `worker` in ms (cost policy) or requests.
    [[nodiscard]] double load(std::size_t worker) const;
    // Requests queued or in flight on `worker`.
    [[nodiscard]] std::size_t queued(std::size_t worker) const;

private:
    struct Open {
        std::size_t worker = 0;
        double estimateMs = 0.0;
        bool running = false;
        double startedMs = 0.0;
        bool held = false; // hold(): nothing for the table to learn
    };
    struct Worker {
        std::size_t open = 0;
        bool excluded = false;
    };
    [[nodiscard]] double loadLocked(std::size_t worker, double now) const;
    [[nodiscard]] double estimateLocked(std::size_t worker, const RequestShape& request) const;
    // The worker assign() picks for `request`, or none when all are full.
    [[nodiscard]] std::optional<std::size_t>
    chooseLocked(const RequestShape& request, std::size_t maxQueued, std::size_t roundRobin) const;
    // What is ahead of request `serial` on `worker`: the open requests of
    // smaller serial, into ticket.ahead and ticket.waitMs.
    void aheadLocked(Ticket& ticket, double now) const;

    const Policy mPolicy;
    Clock mClock;
    mutable std::mutex mMutex;
    std::vector<Worker> mWorkers;
    std::unordered_map<std::uint64_t, Open> mOpen;
    std::shared_ptr<CostTable> mTable;
    std::uint64_t mNextSerial = 1;
    std::size_t mNextRoundRobin = 0;
};

} // namespace marion::balancer
