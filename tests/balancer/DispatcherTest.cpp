// Dispatch policies (balancer/Dispatcher.h) with a fake clock and a fixed
// cost table.
#include <marion/balancer/Dispatcher.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace marion::balancer {
namespace {

struct FakeClock {
    double now = 1000.0;
    Dispatcher::Clock clock() {
        return [this] {
            return now;
        };
    }
};

// Two layers; worker w renders mask m in (m + 1) x 10 x speed[w] ms at the
// reference size of 100 pixels, linear in pixels.
std::shared_ptr<CostTable> table(std::vector<double> speeds) {
    auto t = std::make_shared<CostTable>(std::vector<std::string>{"a", "b"}, speeds.size(), 100.0);
    for (std::size_t w = 0; w < speeds.size(); ++w) {
        t->setResolutionExponent(w, 1.0);
        for (std::uint64_t m = 0; m < 4; ++m) {
            t->setEntry(w, m, {static_cast<double>(m + 1) * 10.0 * speeds[w], 0.0, 3});
        }
    }
    return t;
}

TEST(DispatcherTest, PolicyNamesRoundTrip) {
    for (const Policy p : {Policy::Cost, Policy::LeastQueue, Policy::RoundRobin}) {
        EXPECT_EQ(parsePolicy(policyName(p)), p);
    }
    EXPECT_FALSE(parsePolicy("fastest"));
}

TEST(DispatcherTest, CostPolicyCountsQueuedEstimatesAndWhatRemainsInFlight) {
    FakeClock clock;
    Dispatcher dispatcher(Policy::Cost, 2, clock.clock());
    dispatcher.setTable(table({1.0, 1.0}));
    const auto heavy = dispatcher.assign({3, 100.0}); // 40 ms
    ASSERT_TRUE(heavy);
    EXPECT_EQ(heavy->worker, 0u);
    EXPECT_DOUBLE_EQ(heavy->estimateMs, 40.0);
    // Three light ones (10 ms) all fit on worker 1 before it reaches 40.
    for (int i = 0; i < 3; ++i) {
        EXPECT_EQ(dispatcher.assign({0, 100.0})->worker, 1u) << i;
    }
    EXPECT_DOUBLE_EQ(dispatcher.load(1), 30.0);
    // In flight for 25 ms: 15 ms remain on worker 0.
    dispatcher.started(*heavy);
    clock.now += 25.0;
    EXPECT_DOUBLE_EQ(dispatcher.load(0), 15.0);
    EXPECT_EQ(dispatcher.assign({0, 100.0})->worker, 0u);
    // Overdue work counts as nothing left, and a clock that jumps back as
    // the whole estimate, never more.
    clock.now += 1000.0;
    EXPECT_DOUBLE_EQ(dispatcher.load(0), 10.0);
    clock.now -= 5000.0;
    EXPECT_DOUBLE_EQ(dispatcher.load(0), 50.0);
}

TEST(DispatcherTest, CostPolicySendsHeavyWorkToTheFasterDevice) {
    FakeClock clock;
    Dispatcher dispatcher(Policy::Cost, 2, clock.clock());
    dispatcher.setTable(table({3.0, 1.0})); // worker 1 is three times faster
    // Loads after adding the request (w0, w1): (120, 40), (120, 80), then a
    // tie at (120, 120) goes to the lower index, then (240, 120).
    EXPECT_EQ(dispatcher.assign({3, 100.0})->worker, 1u);
    EXPECT_EQ(dispatcher.assign({3, 100.0})->worker, 1u);
    EXPECT_EQ(dispatcher.assign({3, 100.0})->worker, 0u);
    EXPECT_EQ(dispatcher.assign({3, 100.0})->worker, 1u);
}

TEST(DispatcherTest, CostPolicyMatchesBruteForceOnRandomSchedules) {
    std::mt19937 random(7);
    for (int trial = 0; trial < 50; ++trial) {
        FakeClock clock;
        const std::size_t workers = 1 + random() % 5;
        std::vector<double> speeds;
        for (std::size_t w = 0; w < workers; ++w) {
            // Integral speeds, sizes and clock steps: every load is exact, so
            // ties are real ties and must go to the lowest index.
            speeds.push_back(static_cast<double>(1 + random() % 4));
        }
        const auto costs = table(speeds);
        Dispatcher dispatcher(Policy::Cost, workers, clock.clock());
        dispatcher.setTable(costs);
        struct Open {
            Dispatcher::Ticket ticket;
            RequestShape shape;
            bool running;
            double started;
        };
        std::vector<Open> open;
        for (int step = 0; step < 200; ++step) {
            clock.now += static_cast<double>(random() % 20);
            const int action = static_cast<int>(random() % 4);
            if (action == 0 && !open.empty()) {
                const std::size_t i = random() % open.size();
                dispatcher.completed(open[i].ticket, open[i].shape, -1.0);
                open.erase(open.begin() + static_cast<std::ptrdiff_t>(i));
                continue;
            }
            if (action == 1) {
                for (Open& o : open) {
                    if (!o.running) {
                        dispatcher.started(o.ticket);
                        o.running = true;
                        o.started = clock.now;
                        break;
                    }
                }
                continue;
            }
            const RequestShape shape{random() % 4, static_cast<double>(100 * (1 + random() % 4))};
            // Brute force: the load of each worker from the open list, plus
            // this request's estimate there; the lowest, lowest index on ties.
            std::size_t best = 0;
            double bestLoad = std::numeric_limits<double>::infinity();
            for (std::size_t w = 0; w < workers; ++w) {
                double load = costs->estimateMs(w, shape);
                for (const Open& o : open) {
                    if (o.ticket.worker == w) {
                        load += o.running
                                    ? std::clamp(o.ticket.estimateMs - (clock.now - o.started), 0.0,
                                                 o.ticket.estimateMs)
                                    : o.ticket.estimateMs;
                    }
                }
                std::size_t openOn = 0;
                std::size_t openOnBest = 0;
                for (const Open& o : open) {
                    openOn += o.ticket.worker == w ? 1 : 0;
                    openOnBest += o.ticket.worker == best ? 1 : 0;
                }
                if (load < bestLoad || (load == bestLoad && openOn < openOnBest)) {
                    best = w;
                    bestLoad = load;
                }
            }
            const auto ticket = dispatcher.assign(shape);
            ASSERT_TRUE(ticket);
            ASSERT_EQ(ticket->worker, best) << "trial " << trial << " step " << step;
            open.push_back({*ticket, shape, false, 0.0});
        }
    }
}

TEST(DispatcherTest, LeastQueueAndRoundRobinIgnoreCosts) {
    Dispatcher leastQueue(Policy::LeastQueue, 3);
    leastQueue.setTable(table({1.0, 1.0, 1.0}));
    const auto a = leastQueue.assign({3, 100.0});
    EXPECT_EQ(a->worker, 0u);
    EXPECT_EQ(leastQueue.assign({0, 100.0})->worker, 1u);
    EXPECT_EQ(leastQueue.assign({0, 100.0})->worker, 2u);
    leastQueue.completed(*a, {3, 100.0});
    EXPECT_EQ(leastQueue.assign({0, 100.0})->worker, 0u);

    Dispatcher roundRobin(Policy::RoundRobin, 3);
    for (std::size_t i = 0; i < 7; ++i) {
        EXPECT_EQ(roundRobin.assign({0, 1.0})->worker, i % 3);
    }
}

TEST(DispatcherTest, AllZeroEstimatesBalanceByQueueLength) {
    Dispatcher dispatcher(Policy::Cost, 3);
    dispatcher.setTable(table({0.0, 0.0, 0.0}));
    for (std::size_t i = 0; i < 9; ++i) {
        EXPECT_EQ(dispatcher.assign({3, 100.0})->worker, i % 3) << i;
    }
}

TEST(DispatcherTest, FullWorkersAreRefusedAndOneWorkerTakesEverything) {
    Dispatcher dispatcher(Policy::Cost, 1);
    dispatcher.setTable(table({1.0}));
    EXPECT_TRUE(dispatcher.assign({1, 100.0}, 2));
    EXPECT_TRUE(dispatcher.assign({1, 100.0}, 2));
    EXPECT_FALSE(dispatcher.assign({1, 100.0}, 2));
    EXPECT_EQ(dispatcher.queued(0), 2u);
}

TEST(DispatcherTest, ReplacingAQueuedRequestChangesItsEstimateNotItsWorker) {
    Dispatcher dispatcher(Policy::Cost, 2);
    dispatcher.setTable(table({1.0, 1.0}));
    const auto ticket = dispatcher.assign({0, 100.0});
    const auto replaced = dispatcher.replace(*ticket, {3, 100.0});
    EXPECT_EQ(replaced.worker, ticket->worker);
    EXPECT_DOUBLE_EQ(replaced.estimateMs, 40.0);
    EXPECT_DOUBLE_EQ(dispatcher.load(ticket->worker), 40.0);
}

TEST(DispatcherTest, ATicketSaysWhatWaitsAheadOfIt) {
    FakeClock clock;
    Dispatcher dispatcher(Policy::Cost, 1, clock.clock());
    dispatcher.setTable(table({1.0}));
    const auto first = dispatcher.assign({3, 100.0}); // 40 ms
    EXPECT_EQ(first->ahead, 0u);
    EXPECT_DOUBLE_EQ(first->waitMs, 0.0);
    const auto second = dispatcher.assign({0, 100.0}); // 10 ms
    EXPECT_EQ(second->ahead, 1u);
    EXPECT_DOUBLE_EQ(second->waitMs, 40.0);
    // The forecast counts nothing: asking twice gives the same.
    for (int i = 0; i < 2; ++i) {
        const auto forecast = dispatcher.forecast({1, 100.0});
        EXPECT_EQ(forecast->serial, 0u);
        EXPECT_EQ(forecast->ahead, 2u);
        EXPECT_DOUBLE_EQ(forecast->waitMs, 50.0);
        EXPECT_DOUBLE_EQ(forecast->estimateMs, 20.0);
    }
    // 30 ms into the first, the second's replacement waits for what remains
    // of it only: it keeps its place, before anything assigned later.
    const auto third = dispatcher.assign({0, 100.0});
    dispatcher.started(*first);
    clock.now += 30.0;
    const auto replaced = dispatcher.replace(*second, {3, 100.0});
    EXPECT_EQ(replaced.ahead, 1u);
    EXPECT_DOUBLE_EQ(replaced.waitMs, 10.0);
    EXPECT_DOUBLE_EQ(dispatcher.replace(*third, {0, 100.0}).waitMs, 50.0);
    // Without a table the wait is unknown; the requests ahead still count.
    Dispatcher untimed(Policy::LeastQueue, 1);
    (void)untimed.assign({0, 100.0});
    const auto queued = untimed.assign({0, 100.0});
    EXPECT_EQ(queued->ahead, 1u);
    EXPECT_DOUBLE_EQ(queued->waitMs, 0.0);
}

TEST(DispatcherTest, HeldWorkCountsInTheWaitButTeachesTheTableNothing) {
    FakeClock clock;
    Dispatcher dispatcher(Policy::Cost, 1, clock.clock());
    dispatcher.setTable(table({1.0}));
    const Dispatcher::Ticket warp = dispatcher.hold(0, 15.0);
    EXPECT_DOUBLE_EQ(dispatcher.load(0), 15.0);
    EXPECT_EQ(dispatcher.queued(0), 0u);
    const auto render = dispatcher.assign({0, 100.0}, 1); // room for one request
    ASSERT_TRUE(render.has_value());
    EXPECT_EQ(render->ahead, 1u);
    EXPECT_DOUBLE_EQ(render->waitMs, 15.0);
    const double before = dispatcher.tableSnapshot()->estimateMs(0, {0, 100.0});
    dispatcher.started(warp);
    dispatcher.completed(warp, {0, 100.0}, 500.0);
    EXPECT_DOUBLE_EQ(dispatcher.tableSnapshot()->estimateMs(0, {0, 100.0}), before);
    EXPECT_DOUBLE_EQ(dispatcher.load(0), 10.0);
    EXPECT_DOUBLE_EQ(dispatcher.hold(0, std::nan("")).estimateMs, 0.0);
}

TEST(DispatcherTest, CompletedWorkRefinesTheTable) {
    Dispatcher dispatcher(Policy::Cost, 1);
    const auto costs = table({1.0});
    dispatcher.setTable(costs);
    for (int i = 0; i < 200; ++i) {
        const auto ticket = dispatcher.assign({2, 100.0});
        dispatcher.started(*ticket);
        dispatcher.completed(*ticket, {2, 100.0}, 90.0);
    }
    EXPECT_NEAR(costs->estimateMs(0, {2, 100.0}), 90.0, 0.1);
    EXPECT_EQ(dispatcher.queued(0), 0u);
}

TEST(DispatcherTest, ADeadWorkersOpenTicketsAreHandedBackNotLost) {
    Dispatcher dispatcher(Policy::LeastQueue, 2);
    const auto a = dispatcher.assign({0, 1.0}); // worker 0
    const auto b = dispatcher.assign({0, 1.0}); // worker 1
    const auto c = dispatcher.assign({0, 1.0}); // worker 0
    const std::vector<Dispatcher::Ticket> orphans = dispatcher.exclude(0);
    ASSERT_EQ(orphans.size(), 2u);
    EXPECT_EQ(orphans[0].serial, a->serial);
    EXPECT_EQ(orphans[1].serial, c->serial);
    EXPECT_EQ(dispatcher.queued(0), 0u);
    // Everything new goes to the living worker.
    for (int i = 0; i < 3; ++i) {
        EXPECT_EQ(dispatcher.assign({0, 1.0})->worker, 1u);
    }
    (void)b;
}

} // namespace
} // namespace marion::balancer
