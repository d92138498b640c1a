// The render worker's command queue: which command the GL thread gets next,
// which swaps fold together, and what stopping leaves to answer.
#include "WorkerCommands.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

namespace marion::server {
namespace {

using namespace std::chrono_literals;

std::shared_ptr<const CellData> cellNamed(const std::string& name) {
    auto cell = std::make_shared<CellData>();
    cell->name = name;
    return cell;
}

command::Render renderOf(std::shared_ptr<RenderMailbox> mailbox) {
    return command::Render{std::move(mailbox)};
}

TEST(WorkerCommandsTest, SwapsComeFirstThenSamplesThenRendersEachInOrder) {
    CommandQueue queue;
    const auto first = std::make_shared<RenderMailbox>(std::weak_ptr<FrameSink>());
    const auto second = std::make_shared<RenderMailbox>(std::weak_ptr<FrameSink>());
    ASSERT_TRUE(queue.push(renderOf(first)));
    ASSERT_TRUE(queue.push(command::Sample{.mask = 1}));
    ASSERT_TRUE(queue.push(renderOf(second)));
    ASSERT_TRUE(queue.push(command::Sample{.mask = 2}));
    ASSERT_TRUE(queue.push(command::FinishScene{true}));
    ASSERT_TRUE(queue.push(command::SwapCell{cellNamed("b")}));

    const std::stop_source stop;
    const auto next = [&] {
        std::optional<Command> command = queue.pop(stop.get_token());
        EXPECT_TRUE(command.has_value());
        return std::move(*command);
    };
    EXPECT_TRUE(std::holds_alternative<command::FinishScene>(next()));
    EXPECT_TRUE(std::holds_alternative<command::SwapCell>(next()));
    EXPECT_EQ(std::get<command::Sample>(next()).mask, 1u);
    EXPECT_EQ(std::get<command::Sample>(next()).mask, 2u);
    EXPECT_EQ(std::get<command::Render>(next()).mailbox, first);
    EXPECT_EQ(std::get<command::Render>(next()).mailbox, second);
}

TEST(WorkerCommandsTest, WarpsGoBeforeRendersButNeverStarveThem) {
    CommandQueue queue;
    const auto mailbox = std::make_shared<RenderMailbox>(std::weak_ptr<FrameSink>());
    const auto warp = [](std::uint64_t id) {
        command::Warp command;
        command.frame.id = id;
        return command;
    };
    ASSERT_TRUE(queue.push(renderOf(mailbox)));
    ASSERT_TRUE(queue.push(renderOf(mailbox)));
    for (std::uint64_t id = 1; id <= 5; ++id) {
        ASSERT_TRUE(queue.push(warp(id)));
    }
    const std::stop_source stop;
    std::string order;
    for (int i = 0; i < 7; ++i) {
        std::optional<Command> command = queue.pop(stop.get_token());
        ASSERT_TRUE(command.has_value());
        if (const auto* w = std::get_if<command::Warp>(&*command)) {
            order += std::to_string(w->frame.id);
        } else {
            order += 'R';
        }
    }
    // WARPS_PER_RENDER (2) warps, then a render; with no render waiting any
    // more, the rest of the warps.
    static_assert(CommandQueue::WARPS_PER_RENDER == 2);
    EXPECT_EQ(order, "12R34R5");
}

TEST(WorkerCommandsTest, TheNewestCellSwapReplacesAWaitingOneAndTheShaderReload) {
    CommandQueue queue;
    ASSERT_TRUE(queue.push(command::ReloadShaders{}));
    ASSERT_TRUE(queue.push(command::ReloadShaders{})); // one reload reads the files as they are
    ASSERT_TRUE(queue.push(command::SwapCell{cellNamed("a")}));
    ASSERT_TRUE(queue.push(command::ReloadShaders{})); // the new cell's renderer compiles anew
    ASSERT_TRUE(queue.push(command::SwapCell{cellNamed("b")}));
    const std::vector<Command> rest = queue.close();
    ASSERT_EQ(rest.size(), 1u);
    EXPECT_EQ(std::get<command::SwapCell>(rest[0]).cell->name, "b");
}

TEST(WorkerCommandsTest, ASwapWaitsWhileACellShadersOrACommitAreQueued) {
    CommandQueue queue;
    EXPECT_FALSE(queue.swapWaiting());
    ASSERT_TRUE(queue.push(command::Sample{}));
    ASSERT_TRUE(queue.push(command::PrepareScene{}));
    ASSERT_TRUE(queue.push(command::FinishScene{false}));
    EXPECT_FALSE(queue.swapWaiting()) << "preparing or dropping a scene changes no frame";
    ASSERT_TRUE(queue.push(command::FinishScene{true}));
    EXPECT_TRUE(queue.swapWaiting());

    const std::stop_source stop;
    for (int i = 0; i < 3; ++i) {
        (void)queue.pop(stop.get_token());
    }
    EXPECT_FALSE(queue.swapWaiting()) << "the commit was taken";
    ASSERT_TRUE(queue.push(command::ReloadShaders{}));
    EXPECT_TRUE(queue.swapWaiting());
    (void)queue.pop(stop.get_token());
    ASSERT_TRUE(queue.push(command::SwapCell{cellNamed("c")}));
    EXPECT_TRUE(queue.swapWaiting());
}

TEST(WorkerCommandsTest, AStopEndsAWaitingPopAndCloseHandsBackTheRest) {
    CommandQueue queue;
    ASSERT_TRUE(queue.push(command::Sample{.mask = 7}));
    ASSERT_TRUE(queue.push(command::SwapCell{cellNamed("d")}));
    std::stop_source stop;
    stop.request_stop();
    EXPECT_FALSE(queue.pop(stop.get_token()).has_value()) << "a stop goes before what waits";

    std::stop_source later;
    std::jthread stopper([&] {
        std::this_thread::sleep_for(20ms);
        later.request_stop();
    });
    CommandQueue empty;
    EXPECT_FALSE(empty.pop(later.get_token()).has_value());

    const std::vector<Command> rest = queue.close();
    ASSERT_EQ(rest.size(), 2u);
    EXPECT_TRUE(std::holds_alternative<command::SwapCell>(rest[0]));
    EXPECT_EQ(std::get<command::Sample>(rest[1]).mask, 7u);
    EXPECT_FALSE(queue.push(command::Sample{})) << "closed";
    EXPECT_TRUE(queue.close().empty());
}

TEST(WorkerCommandsTest, ReleasedSlotsWakeAWaitingTake) {
    CommandQueue queue;
    EXPECT_TRUE(queue.takeReleased(false).empty());
    std::jthread encoder([&] {
        std::this_thread::sleep_for(20ms);
        queue.release({1, 41});
        queue.release({2, 42});
    });
    std::vector<PixelReadback::Ticket> released = queue.takeReleased(true);
    encoder.join();
    for (const PixelReadback::Ticket ticket : queue.takeReleased(false)) {
        released.push_back(ticket);
    }
    ASSERT_EQ(released.size(), 2u);
    EXPECT_EQ(released[0].serial, 41u);
    EXPECT_EQ(released[1].serial, 42u);
}

} // namespace
} // namespace marion::server
