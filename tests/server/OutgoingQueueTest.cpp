#include "OutgoingQueue.h"

#include <gtest/gtest.h>

namespace marion::server {
namespace {

using namespace std::chrono_literals;

SharedJpeg jpegOf(std::size_t bytes) {
    return std::make_shared<const std::vector<std::uint8_t>>(bytes, std::uint8_t{0xff});
}

TEST(OutgoingQueueTest, MessagesGoOutInOrderWithinTheBudget) {
    OutgoingQueue queue(100);
    EXPECT_TRUE(queue.push({false, "header", {}}));
    EXPECT_TRUE(queue.push({true, {}, jpegOf(50)}));
    EXPECT_EQ(queue.bytes(), 56u);
    // One byte over: refused whole, nothing queued.
    EXPECT_FALSE(queue.push({true, {}, jpegOf(45)}));
    EXPECT_EQ(queue.size(), 2u);
    EXPECT_EQ(queue.bytes(), 56u);
    EXPECT_EQ(queue.front().text, "header");
    queue.pop();
    EXPECT_TRUE(queue.front().binary);
    queue.pop();
    EXPECT_TRUE(queue.empty());
    EXPECT_EQ(queue.bytes(), 0u);
    EXPECT_TRUE(queue.push({true, {}, jpegOf(100)})) << "exactly the budget fits";
}

TEST(OutgoingQueueTest, ASlowViewerSkipsTourFramesInsteadOfQueueingThem) {
    OutgoingQueue queue(1000);
    using Push = OutgoingQueue::TourPush;
    EXPECT_EQ(queue.pushTourFrame("t1", jpegOf(100), 0), Push::Queued);
    // Not yet written (nothing in flight): the newer one takes its place.
    EXPECT_EQ(queue.pushTourFrame("t2-longer", jpegOf(200), 0), Push::Replaced);
    EXPECT_EQ(queue.size(), 2u);
    EXPECT_EQ(queue.front().text, "t2-longer");
    EXPECT_EQ(queue.bytes(), 9u + 200u);
    // Being written (the header in flight): it stays; the next one queues.
    EXPECT_EQ(queue.pushTourFrame("t3", jpegOf(100), 2), Push::Queued);
    EXPECT_EQ(queue.pushTourFrame("t4", jpegOf(100), 2), Push::Replaced);
    EXPECT_EQ(queue.size(), 4u);
    EXPECT_EQ(queue.bytes(), 9u + 200u + 2u + 100u);
    // A text message between tour frames does not stop the replacement.
    EXPECT_TRUE(queue.push({false, "tour ended", {}}));
    EXPECT_EQ(queue.pushTourFrame("t5", jpegOf(100), 2), Push::Replaced);
    EXPECT_EQ(queue.size(), 5u);
    // Over the budget, replaced or not: refused.
    EXPECT_EQ(queue.pushTourFrame("t6", jpegOf(900), 2), Push::OverBudget);
    OutgoingQueue small(50);
    EXPECT_EQ(small.pushTourFrame("t", jpegOf(60), 0), Push::OverBudget);
    EXPECT_TRUE(small.empty());
}

TEST(OutgoingQueueTest, TheRateLimitAllowsOneSecondsBurstThenTheRate) {
    const auto start = std::chrono::steady_clock::time_point{} + 1h;
    RenderRateLimit limit(30.0, start);
    int burst = 0;
    while (limit.take(start)) {
        ++burst;
    }
    EXPECT_EQ(burst, 30);
    EXPECT_FALSE(limit.take(start + 10ms)) << "a third of a token";
    EXPECT_TRUE(limit.take(start + 40ms));
    // A second's idleness refills at most one second's worth.
    int refilled = 0;
    while (limit.take(start + 1h)) {
        ++refilled;
    }
    EXPECT_EQ(refilled, 30);
    // A clock that goes back gives nothing (and does not break the bucket).
    EXPECT_FALSE(limit.take(start));
    EXPECT_TRUE(limit.take(start + 1h + 100ms));
}

} // namespace
} // namespace marion::server
