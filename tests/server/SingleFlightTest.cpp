// Renders shared between connections (server/src/SingleFlight.h) through the
// mailboxes that place them (server/src/RenderMailbox.h): a hit answers at
// once, a leader's frame reaches every waiter under its own id, a leader that
// never renders queues its latest waiters again and drops those whose
// connection moved on, and a frame rendered across an invalidation is shared
// but not kept. The worker is played by the test: take() and complete().
#include "Metrics.h"
#include "RenderMailbox.h"
#include "SingleFlight.h"

#include <marion/data/CellData.h>
#include <marion/scenes/CellScene.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <functional>
#include <utility>
#include <vector>

namespace marion::server::single_flight_test {
namespace {

using nlohmann::json;

std::shared_ptr<const ParameterSchema> cellSchema() {
    CellData cell;
    cell.layers.push_back({"membrane", LayerKind::Surface, {}, {}, {}, {}});
    cell.layers.push_back({"mitochondria", LayerKind::Fibres, {}, {}, {}, {}});
    static const auto result = makeCellSchema(cell);
    return result;
}

// Render `id` of one of a few states (`state` moves the eye).
RenderJob render(std::uint64_t id, int state = 0) {
    RenderMessage m;
    m.id = id;
    m.width = 320;
    m.height = 180;
    Camera camera;
    camera.eye = {0.0f, -30.0f, 12.0f + static_cast<float>(state)};
    camera.target = {0.0f, 0.0f, 0.0f};
    camera.up = {0.0f, 0.0f, 1.0f};
    m.camera = camera;
    return {m, std::chrono::steady_clock::now(), {}};
}

// A connection: what it was sent, parsed.
class Client : public FrameSink {
public:
    void sendFrame(std::string header, SharedJpeg jpeg) override {
        frames.push_back(json::parse(header));
        jpegs.push_back(std::move(jpeg));
    }
    void sendText(std::string message) override { texts.push_back(json::parse(message)); }

    std::vector<json> frames;
    std::vector<SharedJpeg> jpegs;
    std::vector<json> texts;
};

struct Connection {
    std::shared_ptr<Client> client = std::make_shared<Client>();
    std::shared_ptr<RenderMailbox> mailbox =
        std::make_shared<RenderMailbox>(std::weak_ptr<FrameSink>(client));
};

// The workers' queues: one worker, as deep as it need be unless `full`.
class Queues : public RenderQueues {
public:
    std::optional<balancer::Dispatcher::Ticket> push(std::shared_ptr<RenderMailbox> mailbox,
                                                     const balancer::RequestShape&) override {
        if (onPush) {
            std::exchange(onPush, {})(); // once: it may place renders itself
        }
        if (full) {
            return std::nullopt;
        }
        pushed.push_back(std::move(mailbox));
        return balancer::Dispatcher::Ticket{++serial, 0, 0.0, 0, 0.0};
    }
    balancer::Dispatcher::Ticket replace(const balancer::Dispatcher::Ticket&,
                                         const balancer::RequestShape&,
                                         const std::shared_ptr<RenderMailbox>&) override {
        ++replaced;
        return {++serial, 0, 0.0, 0, 0.0};
    }
    [[nodiscard]] std::string whyFull() const override { return "the test's worker is full"; }

    std::vector<std::shared_ptr<RenderMailbox>> pushed;
    int replaced = 0;
    bool full = false;
    std::function<void()> onPush; // runs at the next push, under the pusher's mailbox lock
    std::uint64_t serial = 0;
};

void expectDropped(const json& answer, std::uint64_t id, std::uint64_t replacedBy) {
    EXPECT_EQ(answer["type"], "dropped");
    EXPECT_EQ(answer["id"], id);
    EXPECT_EQ(answer["replaced_by"], replacedBy);
}

class SingleFlightTest : public ::testing::Test {
protected:
    // RenderService::submit without the dispatcher.
    SubmitResult submit(Connection& connection, RenderJob job) {
        return place(connection.mailbox, std::move(job), std::nullopt);
    }
    SubmitResult place(const std::shared_ptr<RenderMailbox>& mailbox, RenderJob job,
                       std::optional<std::uint64_t> rejoining) {
        const RenderMailbox::Route route{
            queues, {}, &flight, flight.keyOf(job.message, cellSchema(), 20.0f)};
        return mailbox->submit(std::move(job), route, rejoining);
    }
    // The worker renders what `connection` has waiting and completes it for
    // those who joined.
    void renderWaiting(Connection& connection) {
        RenderMailbox::Taken taken = connection.mailbox->take();
        ASSERT_TRUE(taken.job.has_value());
        ASSERT_FALSE(taken.job->cacheKey.empty());
        FrameInfo info;
        info.id = taken.job->message.id;
        info.renderMs = 12.0;
        info.cache = FrameSource::Miss;
        flight.complete(taken.job->cacheKey, info, jpeg, nullptr, true);
    }

    // Render 1 leads state 0 on a; b and c join it with renders 2 and 3.
    void leadAndJoin() {
        for (auto [connection, id] : {std::pair{&a, 1u}, std::pair{&b, 2u}, std::pair{&c, 3u}}) {
            const SubmitResult result = submit(*connection, render(id));
            ASSERT_TRUE(result.accepted);
            ASSERT_FALSE(result.cached.has_value());
        }
    }

    Connection a;
    Connection b;
    Connection c;
    Metrics metrics;
    Queues queues;
    // Runs before a waiter whose leader went without an answer is placed again.
    std::function<void(const std::shared_ptr<RenderMailbox>&)> beforeResubmit;
    SingleFlight flight{1 << 20, 85, metrics,
                        [this](const std::shared_ptr<RenderMailbox>& mailbox, RenderJob job,
                               std::uint64_t submission) {
                            if (beforeResubmit) {
                                std::exchange(beforeResubmit, {})(mailbox);
                            }
                            return place(mailbox, std::move(job), submission);
                        }};
    const SharedJpeg jpeg = std::make_shared<const std::vector<std::uint8_t>>(500, 7);
};

TEST_F(SingleFlightTest, AHitIsAnsweredAtOnceUnderItsOwnId) {
    ASSERT_TRUE(submit(a, render(1)).accepted);
    ASSERT_EQ(queues.pushed.size(), 1u);
    renderWaiting(a);

    const SubmitResult hit = submit(b, render(7));
    EXPECT_TRUE(hit.accepted);
    ASSERT_TRUE(hit.cached.has_value());
    EXPECT_EQ(hit.cached->info.id, 7u);
    EXPECT_EQ(hit.cached->info.cache, FrameSource::Hit);
    EXPECT_EQ(hit.cached->info.renderMs, 0.0); // nothing was rendered for it
    EXPECT_EQ(hit.cached->jpeg, jpeg);         // the same bytes, not a copy
    EXPECT_EQ(queues.pushed.size(), 1u);       // nothing queued
    EXPECT_EQ(flight.stats().hits, 1u);

    // Another state is not a hit.
    EXPECT_FALSE(submit(b, render(8, 1)).cached.has_value());
    EXPECT_EQ(queues.pushed.size(), 2u);
}

TEST_F(SingleFlightTest, TheLeadersFrameReachesEveryWaiterUnderItsOwnId) {
    leadAndJoin();
    EXPECT_EQ(queues.pushed.size(), 1u); // one render for three connections
    EXPECT_EQ(flight.stats().shared, 2u);

    renderWaiting(a);
    for (auto [connection, id] : {std::pair{&b, 2u}, std::pair{&c, 3u}}) {
        ASSERT_EQ(connection->client->frames.size(), 1u);
        EXPECT_EQ(connection->client->frames[0]["id"], id);
        EXPECT_EQ(connection->client->frames[0]["cache"], "shared");
        EXPECT_EQ(connection->client->jpegs[0], jpeg);
    }
    EXPECT_TRUE(a.client->frames.empty()); // its worker answers the leader itself
    EXPECT_EQ(flight.stats().inFlight, 0u);
    EXPECT_EQ(flight.stats().entries, 1u);
    // b was answered: its next render replaces nothing.
    EXPECT_FALSE(submit(b, render(4, 1)).replaced.has_value());
}

TEST_F(SingleFlightTest, ANewerRenderLeavesTheOneItJoined) {
    ASSERT_TRUE(submit(a, render(1)).accepted);
    ASSERT_TRUE(submit(b, render(2)).accepted);
    const SubmitResult newer = submit(b, render(3, 1));
    EXPECT_EQ(newer.replaced, std::optional<std::uint64_t>(2));
    EXPECT_EQ(queues.pushed.size(), 2u); // the new state leads

    renderWaiting(a);
    EXPECT_TRUE(b.client->frames.empty()); // render 2 was answered "dropped"
}

TEST_F(SingleFlightTest, AnAbandonedLeadersLatestWaiterLeadsAndASupersededOneIsDropped) {
    leadAndJoin();
    // When b's render is queued again, c sends a newer one: the waiters were
    // taken already, so c's leave() finds nothing and render 3 must be
    // answered by whoever took them.
    queues.onPush = [&] {
        EXPECT_FALSE(submit(c, render(4, 2)).replaced.has_value());
    };

    // a replaces its render before a worker took it: state 0 has no leader.
    const SubmitResult replaced = submit(a, render(5, 1));
    EXPECT_EQ(replaced.replaced, std::optional<std::uint64_t>(1));

    // b leads state 0 now, with its own id (c's render 4 was queued from
    // inside b's push).
    ASSERT_EQ(queues.pushed.size(), 3u);
    EXPECT_EQ(queues.pushed[1], c.mailbox);
    EXPECT_EQ(queues.pushed[2], b.mailbox);
    RenderMailbox::Taken taken = b.mailbox->take();
    ASSERT_TRUE(taken.job.has_value());
    EXPECT_EQ(taken.job->message.id, 2u);
    EXPECT_FALSE(taken.job->cacheKey.empty());
    EXPECT_TRUE(b.client->texts.empty());

    ASSERT_EQ(c.client->texts.size(), 1u);
    expectDropped(c.client->texts[0], 3, 4);
    EXPECT_EQ(metrics.dropped.load(), 1u);
}

TEST_F(SingleFlightTest, AWaiterWhoseConnectionMovedOnIsNotQueuedAgain) {
    ASSERT_TRUE(submit(a, render(1)).accepted);
    ASSERT_TRUE(submit(b, render(2)).accepted);
    // b sends render 3 after its join ended, before render 2 is placed
    // again: placing 2 now would replace the newer render.
    beforeResubmit = [&](const std::shared_ptr<RenderMailbox>& mailbox) {
        EXPECT_EQ(mailbox, b.mailbox);
        EXPECT_FALSE(submit(b, render(3, 1)).replaced.has_value());
    };
    // a replaces render 1 before a worker took it: its waiter goes back.
    EXPECT_EQ(submit(a, render(4, 2)).replaced, std::optional<std::uint64_t>(1));

    ASSERT_EQ(b.client->texts.size(), 1u);
    expectDropped(b.client->texts[0], 2, 3);
    EXPECT_EQ(metrics.dropped.load(), 1u);
    ASSERT_EQ(queues.pushed.size(), 2u); // render 1 (then 4 in its place), render 3
    EXPECT_EQ(queues.pushed[1], b.mailbox);
    RenderMailbox::Taken taken = b.mailbox->take();
    ASSERT_TRUE(taken.job.has_value());
    EXPECT_EQ(taken.job->message.id, 3u);
}

TEST_F(SingleFlightTest, TheLeadersErrorReachesEveryWaiterUnderItsOwnId) {
    leadAndJoin();
    RenderMailbox::Taken taken = a.mailbox->take();
    ASSERT_TRUE(taken.job.has_value());
    flight.abandon(taken.job->cacheKey, ProtocolError{1, ErrorCode::Internal, "injected"});
    for (auto [connection, id] : {std::pair{&b, 2u}, std::pair{&c, 3u}}) {
        ASSERT_EQ(connection->client->texts.size(), 1u);
        EXPECT_EQ(connection->client->texts[0]["type"], "error");
        EXPECT_EQ(connection->client->texts[0]["id"], id);
        EXPECT_EQ(connection->client->texts[0]["message"], "injected");
    }
    EXPECT_EQ(queues.pushed.size(), 1u); // nobody was queued again
    EXPECT_EQ(flight.stats().entries, 0u);
}

TEST_F(SingleFlightTest, ALeaderNoWorkerTakesHandsItsWaitersTheOverload) {
    queues.full = true;
    // b joins a's render after a became its leader, before the worker refused.
    queues.onPush = [&] {
        EXPECT_TRUE(submit(b, render(2)).accepted);
    };
    const SubmitResult refused = submit(a, render(1));
    EXPECT_FALSE(refused.accepted);
    ASSERT_TRUE(refused.error.has_value());
    EXPECT_EQ(refused.error->code, ErrorCode::Overloaded);
    ASSERT_EQ(b.client->texts.size(), 1u);
    EXPECT_EQ(b.client->texts[0]["type"], "error");
    EXPECT_EQ(b.client->texts[0]["id"], 2u);
    EXPECT_EQ(b.client->texts[0]["code"], "overloaded");
    EXPECT_EQ(flight.stats().inFlight, 0u);
}

TEST_F(SingleFlightTest, AFrameRenderedAcrossAnInvalidationIsSharedButNotKept) {
    ASSERT_TRUE(submit(a, render(1)).accepted);
    ASSERT_TRUE(submit(b, render(2)).accepted);
    flight.invalidate(); // the data changed while render 1 was in flight
    renderWaiting(a);
    ASSERT_EQ(b.client->frames.size(), 1u);
    EXPECT_EQ(b.client->frames[0]["id"], 2u);
    EXPECT_EQ(flight.stats().entries, 0u);

    const SubmitResult again = submit(c, render(3));
    EXPECT_FALSE(again.cached.has_value()); // rendered anew, of the new data
    EXPECT_EQ(queues.pushed.size(), 2u);
}

TEST_F(SingleFlightTest, ANewerRenderTakesTheQueuedOnesPlaceAndTicket) {
    ASSERT_TRUE(submit(a, render(1)).accepted);
    const SubmitResult newer = submit(a, render(2, 1));
    EXPECT_EQ(newer.replaced, std::optional<std::uint64_t>(1));
    EXPECT_EQ(queues.pushed.size(), 1u); // one place in the queue
    EXPECT_EQ(queues.replaced, 1);
    RenderMailbox::Taken taken = a.mailbox->take();
    ASSERT_TRUE(taken.job.has_value());
    EXPECT_EQ(taken.job->message.id, 2u);
    EXPECT_EQ(taken.ticket.serial, queues.serial);
    EXPECT_EQ(taken.sink, a.client);
    // Taken: the next render needs a place of its own.
    EXPECT_FALSE(a.mailbox->take().job.has_value());
    ASSERT_TRUE(submit(a, render(3, 2)).accepted);
    EXPECT_EQ(queues.pushed.size(), 2u);
}

} // namespace
} // namespace marion::server::single_flight_test
