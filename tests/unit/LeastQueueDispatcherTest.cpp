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

} // namespace
} // namespace marion::balancer
