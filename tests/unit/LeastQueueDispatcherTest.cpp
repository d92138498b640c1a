#include <marion/balancer/LeastQueueDispatcher.h>

#include <gtest/gtest.h>

#include <thread>
#include <vector>

namespace marion::balancer {
namespace {

TEST(LeastQueueDispatcherTest, TiesGoToTheLowestIndex) {
    LeastQueueDispatcher dispatcher(3);
    EXPECT_EQ(dispatcher.assign(), 0u);
    EXPECT_EQ(dispatcher.assign(), 1u);
    EXPECT_EQ(dispatcher.assign(), 2u);
    EXPECT_EQ(dispatcher.assign(), 0u);
}

TEST(LeastQueueDispatcherTest, CompletedWorkFreesAWorker) {
    LeastQueueDispatcher dispatcher(2);
    (void)dispatcher.assign(); // 0
    (void)dispatcher.assign(); // 1
    (void)dispatcher.assign(); // 0
    dispatcher.complete(0);
    dispatcher.complete(0);
    EXPECT_EQ(dispatcher.load(0), 0u);
    EXPECT_EQ(dispatcher.load(1), 1u);
    EXPECT_EQ(dispatcher.assign(), 0u);
}

TEST(LeastQueueDispatcherTest, LoadsStayConsistentUnderConcurrency) {
    LeastQueueDispatcher dispatcher(4);
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t) {
        threads.emplace_back([&dispatcher] {
            for (int i = 0; i < 10000; ++i) {
                dispatcher.complete(dispatcher.assign());
            }
        });
    }
    for (auto& thread : threads) {
        thread.join();
    }
    for (std::size_t w = 0; w < 4; ++w) {
        EXPECT_EQ(dispatcher.load(w), 0u);
    }
}

TEST(LeastQueueDispatcherTest, CompletingAnIdleWorkerIsABug) {
    LeastQueueDispatcher dispatcher(1);
    EXPECT_DEATH(dispatcher.complete(0), "had no requests");
}

TEST(LeastQueueDispatcherTest, AssignBelowRefusesWhenEveryWorkerIsFull) {
    LeastQueueDispatcher dispatcher(2);
    EXPECT_EQ(dispatcher.assignBelow(1), 0u);
    EXPECT_EQ(dispatcher.assignBelow(1), 1u);
    EXPECT_FALSE(dispatcher.assignBelow(1));
    EXPECT_EQ(dispatcher.load(0), 1u); // a refusal counts nothing
    dispatcher.complete(1);
    EXPECT_EQ(dispatcher.assignBelow(1), 1u);
}

TEST(LeastQueueDispatcherTest, ExcludedWorkersAreSkippedUnlessAllAre) {
    LeastQueueDispatcher dispatcher(3);
    dispatcher.exclude(0);
    EXPECT_EQ(dispatcher.assign(), 1u);
    EXPECT_EQ(dispatcher.assign(), 2u);
    EXPECT_EQ(dispatcher.assign(), 1u);
    dispatcher.exclude(1);
    dispatcher.exclude(2);
    // With none left the choice falls back to all of them: the server
    // answers through a failed worker's error instead of hanging.
    EXPECT_EQ(dispatcher.assign(), 0u);
}

} // namespace
} // namespace marion::balancer
