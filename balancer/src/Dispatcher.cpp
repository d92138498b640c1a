#include <marion/balancer/Dispatcher.h>
#include <marion/core/Assert.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace marion::balancer {

const char* policyName(Policy policy) noexcept {
    switch (policy) {
    case Policy::Cost:
        return "cost";
    case Policy::LeastQueue:
        return "least-queue";
    case Policy::RoundRobin:
        return "round-robin";
    }
    return "cost";
}

std::optional<Policy> parsePolicy(std::string_view name) noexcept {
    for (const Policy policy : {Policy::Cost, Policy::LeastQueue, Policy::RoundRobin}) {
        if (name == policyName(policy)) {
            return policy;
        }
    }
    return std::nullopt;
}

Dispatcher::Dispatcher(Policy policy, std::size_t workers, Clock clock)
    : mPolicy(policy)
    , mClock(std::move(clock))
    , mWorkers(workers) {
    MARION_ASSERT(workers >= 1, "Dispatcher: no workers");
    if (!mClock) {
        mClock = [] {
            return std::chrono::duration<double, std::milli>(
                       std::chrono::steady_clock::now().time_since_epoch())
                .count();
        };
    }
}

void Dispatcher::setTable(std::shared_ptr<CostTable> table) {
    MARION_ASSERT(!table || table->workerCount() == mWorkers.size(),
                  "Dispatcher::setTable(): the table has another number of workers");
    const std::lock_guard lock(mMutex);
    mTable = std::move(table);
}

std::shared_ptr<const CostTable> Dispatcher::table() const {
    const std::lock_guard lock(mMutex);
    return mTable;
}

std::shared_ptr<const CostTable> Dispatcher::tableSnapshot() const {
    const std::lock_guard lock(mMutex);
    return mTable ? std::make_shared<const CostTable>(*mTable) : nullptr;
}

double Dispatcher::estimateLocked(std::size_t worker, const RequestShape& request) const {
    return mTable ? mTable->estimateMs(worker, request) : 0.0;
}

double Dispatcher::loadLocked(std::size_t worker, double now) const {
    if (mPolicy != Policy::Cost || !mTable) {
        return static_cast<double>(mWorkers[worker].open);
    }
    double load = 0.0;
    for (const auto& [serial, open] : mOpen) {
        if (open.worker != worker) {
            continue;
        }
        if (open.running) {
            // A clock that jumps back gives the whole estimate, one that
            // jumps ahead nothing: never negative, never more.
            const double elapsed = now - open.startedMs;
            load += std::clamp(open.estimateMs - elapsed, 0.0, open.estimateMs);
        } else {
            load += open.estimateMs;
        }
    }
    return load;
}

std::optional<std::size_t> Dispatcher::chooseLocked(const RequestShape& request,
                                                    std::size_t maxQueued,
                                                    std::size_t roundRobin) const {
    const bool allExcluded =
        std::all_of(mWorkers.begin(), mWorkers.end(), [](const Worker& w) { return w.excluded; });
    const auto eligible = [&](std::size_t i) {
        return (allExcluded || !mWorkers[i].excluded) && mWorkers[i].open < maxQueued;
    };
    std::optional<std::size_t> chosen;
    if (mPolicy == Policy::RoundRobin) {
        for (std::size_t step = 0; step < mWorkers.size() && !chosen; ++step) {
            const std::size_t i = (roundRobin + step) % mWorkers.size();
            if (eligible(i)) {
                chosen = i;
            }
        }
        return chosen;
    }
    const double now = mClock();
    double best = 0.0;
    for (std::size_t i = 0; i < mWorkers.size(); ++i) {
        if (!eligible(i)) {
            continue;
        }
        // With the cost policy, the load once this request is added:
        // devices of different speeds estimate it differently.
        double load = loadLocked(i, now);
        if (mPolicy == Policy::Cost && mTable) {
            load += estimateLocked(i, request);
        }
        // Equal loads (all estimates 0, say) go to the shorter queue,
        // then to the lower index.
        if (!chosen || load < best || (load == best && mWorkers[i].open < mWorkers[*chosen].open)) {
            chosen = i;
            best = load;
        }
    }
    return chosen;
}

void Dispatcher::aheadLocked(Ticket& ticket, double now) const {
    ticket.ahead = 0;
    ticket.waitMs = 0.0;
    const bool timed = mPolicy == Policy::Cost && mTable;
    for (const auto& [serial, open] : mOpen) {
        if (open.worker != ticket.worker || (ticket.serial != 0 && serial >= ticket.serial)) {
            continue;
        }
        ++ticket.ahead;
        if (timed) {
            ticket.waitMs += open.running ? std::clamp(open.estimateMs - (now - open.startedMs),
                                                       0.0, open.estimateMs)
                                          : open.estimateMs;
        }
    }
}

std::optional<Dispatcher::Ticket> Dispatcher::assign(const RequestShape& request,
                                                     std::size_t maxQueued) {
    const std::lock_guard lock(mMutex);
    const std::optional<std::size_t> chosen = chooseLocked(request, maxQueued, mNextRoundRobin);
    if (!chosen) {
        return std::nullopt;
    }
    if (mPolicy == Policy::RoundRobin) {
        mNextRoundRobin = *chosen + 1;
    }
    Ticket ticket{mNextSerial++, *chosen, estimateLocked(*chosen, request)};
    aheadLocked(ticket, mClock());
    mOpen[ticket.serial] = {ticket.worker, ticket.estimateMs, false, 0.0, false};
    ++mWorkers[ticket.worker].open;
    return ticket;
}

std::optional<Dispatcher::Ticket> Dispatcher::forecast(const RequestShape& request,
                                                       std::size_t maxQueued) const {
    const std::lock_guard lock(mMutex);
    const std::optional<std::size_t> chosen = chooseLocked(request, maxQueued, mNextRoundRobin);
    if (!chosen) {
        return std::nullopt;
    }
    Ticket ticket{0, *chosen, estimateLocked(*chosen, request)};
    aheadLocked(ticket, mClock());
    return ticket;
}

Dispatcher::Ticket Dispatcher::hold(std::size_t worker, double estimateMs) {
    const std::lock_guard lock(mMutex);
    MARION_ASSERT(worker < mWorkers.size(), "Dispatcher::hold(): no such worker");
    Ticket ticket{mNextSerial++, worker,
                  std::isfinite(estimateMs) ? std::max(0.0, estimateMs) : 0.0};
    aheadLocked(ticket, mClock());
    // Counted in the load and the waits only: not a request, so neither in
    // queued() nor against maxQueued.
    mOpen[ticket.serial] = {worker, ticket.estimateMs, false, 0.0, true};
    return ticket;
}

Dispatcher::Ticket Dispatcher::replace(const Ticket& ticket, const RequestShape& request) {
    const std::lock_guard lock(mMutex);
    const auto it = mOpen.find(ticket.serial);
    MARION_ASSERT(it != mOpen.end(), "Dispatcher::replace(): unknown ticket");
    it->second.estimateMs = estimateLocked(ticket.worker, request);
    Ticket replaced{ticket.serial, ticket.worker, it->second.estimateMs};
    aheadLocked(replaced, mClock());
    return replaced;
}

void Dispatcher::started(const Ticket& ticket) {
    const std::lock_guard lock(mMutex);
    const auto it = mOpen.find(ticket.serial);
    MARION_ASSERT(it != mOpen.end(), "Dispatcher::started(): unknown ticket");
    it->second.running = true;
    it->second.startedMs = mClock();
}

void Dispatcher::completed(const Ticket& ticket, const RequestShape& request, double measuredMs) {
    const std::lock_guard lock(mMutex);
    const auto it = mOpen.find(ticket.serial);
    MARION_ASSERT(it != mOpen.end(), "Dispatcher::completed(): unknown or finished ticket");
    const bool held = it->second.held;
    if (!held) {
        MARION_ASSERT(mWorkers[it->second.worker].open > 0,
                      "Dispatcher::completed(): worker had none");
        --mWorkers[it->second.worker].open;
    }
    mOpen.erase(it);
    if (mPolicy == Policy::Cost && mTable && measuredMs >= 0.0 && !held) {
        mTable->refine(ticket.worker, request, measuredMs);
    }
}

std::vector<Dispatcher::Ticket> Dispatcher::exclude(std::size_t worker) {
    const std::lock_guard lock(mMutex);
    MARION_ASSERT(worker < mWorkers.size(), "Dispatcher::exclude(): no such worker");
    mWorkers[worker].excluded = true;
    std::vector<Ticket> orphans;
    for (auto it = mOpen.begin(); it != mOpen.end();) {
        if (it->second.worker == worker) {
            orphans.push_back({it->first, worker, it->second.estimateMs, 0, 0.0});
            it = mOpen.erase(it);
        } else {
            ++it;
        }
    }
    mWorkers[worker].open = 0;
    std::sort(orphans.begin(), orphans.end(),
              [](const Ticket& a, const Ticket& b) { return a.serial < b.serial; });
    return orphans;
}

double Dispatcher::load(std::size_t worker) const {
    const std::lock_guard lock(mMutex);
    MARION_ASSERT(worker < mWorkers.size(), "Dispatcher::load(): no such worker");
    return loadLocked(worker, mClock());
}

std::size_t Dispatcher::queued(std::size_t worker) const {
    const std::lock_guard lock(mMutex);
    MARION_ASSERT(worker < mWorkers.size(), "Dispatcher::queued(): no such worker");
    return mWorkers[worker].open;
}

} // namespace marion::balancer
