// The WebSocket session (server/src/WebSocketSession.h) driven in-process
// over Beast's test::stream: the same session code the server runs over
// TCP, with the stream configuration it applies (read limit, no transport
// timeout, the Server header), against a client on the other end. No
// RenderService (that needs GL): a render within the rate limit is answered
// not_ready, which is the answer the protocol gives before the workers are
// up; frames come in through the session's FrameSink as a worker's would.

#include "WebSocketSessionImpl.h"

#include <boost/beast/_experimental/test/stream.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <functional>
#include <thread>

namespace marion::server {
// The session over the test transport: every member, as the server's.
template class BasicWebSocketSession<boost::beast::test::stream>;
} // namespace marion::server

using namespace marion;
using namespace marion::server;

namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;

using TestSession = BasicWebSocketSession<beast::test::stream>;
using Client = websocket::stream<beast::test::stream>;

// One message as the client read it, or the error that ended reading.
struct Received {
    beast::error_code error;
    bool binary = false;
    std::string data;

    [[nodiscard]] nlohmann::json json() const { return nlohmann::json::parse(data); }
};

// A server state with a dataset (no workers) and the io that runs both
// ends; the test's thread runs it.
class SessionHarness {
public:
    explicit SessionHarness(ServerConfig config)
        : mState(std::move(config)) {
        auto schema = std::make_shared<ParameterSchema>();
        schema->add({"effects.fog", ParameterType::Number, 0, 1, 0.0, "effects", "fog"});
        auto dataset = std::make_shared<Dataset>();
        dataset->name = "test-cell";
        dataset->schema = schema;
        dataset->schemaJson = schema->toJson();
        dataset->layersJson = "[]";
        dataset->sceneJson = R"({"name": "test", "build": "0", "timeline": null})";
        mState.setDataset(std::move(dataset));
    }

    [[nodiscard]] ServerState& state() { return mState; }

    // Runs the io until `done` holds; false after `timeout` without.
    bool runUntil(const std::function<bool()>& done,
                  std::chrono::milliseconds timeout = std::chrono::seconds(10)) {
        const auto end = std::chrono::steady_clock::now() + timeout;
        while (!done()) {
            if (std::chrono::steady_clock::now() > end) {
                return false;
            }
            if (mState.io.stopped()) {
                mState.io.restart();
            }
            mState.io.run_one_for(std::chrono::milliseconds(10));
        }
        return true;
    }

    // A client connected to a new session: the upgrade request is read off
    // the server's end as HttpSession reads it, the session started on it,
    // and the handshake completed. `session` receives the session.
    std::unique_ptr<Client> connect(std::shared_ptr<TestSession>* session = nullptr,
                                    const std::string& target = "/ws") {
        beast::test::stream serverEnd(mState.io);
        auto client = std::make_unique<Client>(mState.io);
        client->next_layer().connect(serverEnd);
        bool handshaken = false;
        beast::error_code handshakeError;
        websocket::response_type response;
        client->async_handshake(response, "localhost", target, [&](beast::error_code error) {
            handshakeError = error;
            handshaken = true;
        });
        beast::flat_buffer buffer;
        http::request<http::string_body> request;
        std::shared_ptr<TestSession> started;
        http::async_read(serverEnd, buffer, request, [&](beast::error_code error, std::size_t) {
            EXPECT_FALSE(error) << error.message();
            EXPECT_TRUE(websocket::is_upgrade(request));
            started = std::make_shared<TestSession>(std::move(serverEnd), mState);
            started->start(std::move(request));
        });
        EXPECT_TRUE(runUntil([&] { return handshaken; })) << "no handshake";
        // The session's accept handler, posted when its answer was written.
        mState.io.poll();
        EXPECT_FALSE(handshakeError) << handshakeError.message();
        EXPECT_EQ(response[http::field::server], "marion");
        if (session != nullptr) {
            *session = started;
        }
        return client;
    }

    // The next message `client` reads (or the error, with its close reason
    // in client.reason()).
    Received read(Client& client) {
        Received received;
        bool done = false;
        beast::flat_buffer buffer;
        client.async_read(buffer, [&](beast::error_code error, std::size_t) {
            received.error = error;
            done = true;
        });
        if (!runUntil([&] { return done; })) {
            ADD_FAILURE() << "nothing read";
            // Cancel the read so its handler, which refers to this frame,
            // runs before it is gone.
            beast::get_lowest_layer(client).close();
            (void)runUntil([&] { return done; });
        }
        received.binary = client.got_binary();
        received.data = beast::buffers_to_string(buffer.cdata());
        return received;
    }

    void write(Client& client, const std::string& text, bool binary = false) {
        bool done = false;
        client.binary(binary);
        client.async_write(boost::asio::buffer(text), [&](beast::error_code error, std::size_t) {
            EXPECT_FALSE(error) << error.message();
            done = true;
        });
        EXPECT_TRUE(runUntil([&] { return done; }));
    }

    // Reads until the session closes the connection; the close code, or
    // -1 when it was not closed with one.
    int readUntilClosed(Client& client, std::vector<Received>* before = nullptr) {
        for (int i = 0; i < 10000; ++i) {
            Received received = read(client);
            if (received.error == websocket::error::closed) {
                return client.reason().code;
            }
            if (received.error) {
                ADD_FAILURE() << "read failed: " << received.error.message();
                return -1;
            }
            if (before != nullptr) {
                before->push_back(std::move(received));
            }
        }
        ADD_FAILURE() << "never closed";
        return -1;
    }

private:
    ServerState mState;
};

ServerConfig sessionConfig() {
    ServerConfig config;
    config.maxMessageBytes = 1024;
    return config;
}

SharedJpeg jpegOf(std::size_t size, std::uint8_t fill) {
    return std::make_shared<const std::vector<std::uint8_t>>(size, fill);
}

std::string renderJson(int id) {
    return R"({"type": "render", "id": )" + std::to_string(id) + R"(, "width": 64, "height": 36})";
}

TEST(WebSocketSessionTest, HelloIsAnsweredWithTheWelcomeAndItsLimits) {
    SessionHarness harness(sessionConfig());
    std::shared_ptr<TestSession> session;
    const auto client = harness.connect(&session);
    EXPECT_EQ(harness.state().sessionCount(), 1u);
    harness.write(*client, R"({"type": "hello"})");
    const Received welcome = harness.read(*client);
    ASSERT_FALSE(welcome.error) << welcome.error.message();
    EXPECT_FALSE(welcome.binary);
    EXPECT_EQ(welcome.json()["type"], "welcome");
    EXPECT_EQ(welcome.json()["dataset"]["name"], "test-cell");
    EXPECT_EQ(welcome.json()["limits"]["max_message_bytes"], 1024);
}

TEST(WebSocketSessionTest, AMessageOverTheReadLimitClosesWith1009) {
    SessionHarness harness(sessionConfig());
    const auto client = harness.connect();
    // At the limit: read, and answered (it is no JSON).
    harness.write(*client, std::string(1024, 'x'));
    const Received answer = harness.read(*client);
    ASSERT_FALSE(answer.error) << answer.error.message();
    EXPECT_EQ(answer.json()["code"], "bad_json");
    // One byte over: closed as too big, and the session is gone.
    harness.write(*client, std::string(1025, 'x'));
    EXPECT_EQ(harness.readUntilClosed(*client), websocket::close_code::too_big);
    EXPECT_TRUE(harness.runUntil([&] { return harness.state().sessionCount() == 0; }));
}

TEST(WebSocketSessionTest, GarbageIsAnErrorAndTheSessionStaysUp) {
    SessionHarness harness(sessionConfig());
    const auto client = harness.connect();
    const struct {
        std::string message;
        bool binary;
        const char* code;
    } cases[] = {
        {"{\"type\": \"render\", ", false, "bad_json"},
        {R"({"type": "render", "id": NaN})", false, "bad_json"},
        {"[1, 2, 3]", false, "bad_type"},
        {R"({"type": "teleport"})", false, "bad_type"},
        {R"({"type": "hello"})", true, "bad_type"},
    };
    for (const auto& c : cases) {
        harness.write(*client, c.message, c.binary);
        const Received answer = harness.read(*client);
        ASSERT_FALSE(answer.error) << c.message << ": " << answer.error.message();
        const nlohmann::json error = answer.json();
        EXPECT_EQ(error["type"], "error") << c.message;
        EXPECT_EQ(error["code"], c.code) << c.message;
        EXPECT_TRUE(error["id"].is_null()) << c.message;
    }
    harness.write(*client, R"({"type": "hello"})");
    EXPECT_EQ(harness.read(*client).json()["type"], "welcome");
    EXPECT_EQ(harness.state().sessionCount(), 1u);
}

TEST(WebSocketSessionTest, ARenderBurstOverTheRateLimitIsAnsweredRateLimited) {
    ServerConfig config = sessionConfig();
    // A burst of one second's worth: two renders, then one every 0.5 s,
    // far longer than the five below take to arrive.
    config.maxRenderRate = 2.0;
    SessionHarness harness(config);
    const auto client = harness.connect();
    for (int id = 1; id <= 5; ++id) {
        harness.write(*client, renderJson(id));
    }
    // Every render gets exactly one answer, with its id: those within the
    // burst go on (and, with no workers yet, are not ready), the rest are
    // refused as rate limited.
    for (int id = 1; id <= 5; ++id) {
        const Received answer = harness.read(*client);
        ASSERT_FALSE(answer.error) << answer.error.message();
        const nlohmann::json error = answer.json();
        EXPECT_EQ(error["type"], "error");
        EXPECT_EQ(error["id"], id);
        EXPECT_EQ(error["code"], id <= 2 ? "not_ready" : "rate_limited") << error.dump();
        if (id > 2) {
            EXPECT_EQ(error["message"], "more than 2 renders per second on this connection");
        }
    }
    EXPECT_EQ(harness.state().metrics.errors(ErrorCode::RateLimited), 3u);
    // The connection stays open.
    harness.write(*client, R"({"type": "hello"})");
    EXPECT_EQ(harness.read(*client).json()["type"], "welcome");
}

TEST(WebSocketSessionTest, AFrameIsItsHeaderThenItsJpegWhateverComesBetween) {
    SessionHarness harness(sessionConfig());
    std::shared_ptr<TestSession> session;
    const auto client = harness.connect(&session);
    // Three workers answer at once, from their own threads, while the io
    // thread writes: frames, and texts (errors, dropped) between them.
    constexpr int WORKERS = 3;
    constexpr int FRAMES = 40;
    {
        std::atomic<int> finished{0};
        std::vector<std::jthread> workers;
        for (int w = 0; w < WORKERS; ++w) {
            workers.emplace_back([&session, &finished, w] {
                for (int i = 0; i < FRAMES; ++i) {
                    const int id = w * 1000 + i;
                    session->sendFrame(R"({"type": "frame", "id": )" + std::to_string(id) + "}",
                                       jpegOf(3000 + static_cast<std::size_t>(i) * 50,
                                              static_cast<std::uint8_t>(id % 251)));
                    session->sendText(R"({"type": "dropped", "id": )" + std::to_string(id) + "}");
                }
                finished.fetch_add(1);
            });
        }
        while (finished.load() < WORKERS) {
            harness.state().io.poll();
        }
    }
    std::vector<int> nextOf(WORKERS, 0);
    int frames = 0;
    int texts = 0;
    while (frames < WORKERS * FRAMES || texts < WORKERS * FRAMES) {
        const Received text = harness.read(*client);
        ASSERT_FALSE(text.error) << text.error.message();
        ASSERT_FALSE(text.binary) << "a JPEG without its header after " << frames << " frames";
        const nlohmann::json message = text.json();
        const int id = message["id"];
        if (message["type"] == "dropped") {
            ++texts;
            continue;
        }
        ASSERT_EQ(message["type"], "frame");
        ++frames;
        // Each worker's frames in the order it sent them.
        EXPECT_EQ(id % 1000, nextOf[static_cast<std::size_t>(id / 1000)]++);
        const Received jpeg = harness.read(*client);
        ASSERT_FALSE(jpeg.error) << jpeg.error.message();
        ASSERT_TRUE(jpeg.binary) << "frame " << id << " is followed by " << jpeg.data;
        EXPECT_EQ(jpeg.data.size(), 3000u + static_cast<std::size_t>(id % 1000) * 50);
        EXPECT_EQ(static_cast<std::uint8_t>(jpeg.data.front()), id % 251);
    }
    EXPECT_EQ(nextOf, std::vector<int>(WORKERS, FRAMES));
}

TEST(WebSocketSessionTest, APeerThatDoesNotReadIsClosed1008OverThePendingBytes) {
    ServerConfig config = sessionConfig();
    config.maxPendingBytes = 64 * 1024;
    SessionHarness harness(config);
    std::shared_ptr<TestSession> session;
    const auto client = harness.connect(&session);
    // test::stream takes every write at once, so a peer that does not read
    // is played by frames that all arrive before the first write completes,
    // as they do while a TCP peer's window is full and that write waits.
    // Three 16 KiB frames fit in 64 KiB; the fourth does not.
    for (int id = 1; id <= 8; ++id) {
        session->sendFrame(R"({"type": "frame", "id": )" + std::to_string(id) + "}",
                           jpegOf(16 * 1024, static_cast<std::uint8_t>(id)));
    }
    std::vector<Received> before;
    EXPECT_EQ(harness.readUntilClosed(*client, &before), websocket::close_code::policy_error);
    EXPECT_NE(std::string(client->reason().reason.c_str()).find("the client does not read"),
              std::string::npos)
        << client->reason().reason.c_str();
    // Nothing beyond what was queued within the budget (three frames and
    // the fourth's header, queued before its JPEG went over) was sent; the
    // close goes out after the write in flight, before the rest.
    EXPECT_LE(before.size(), 7u);
    EXPECT_TRUE(harness.runUntil([&] { return harness.state().sessionCount() == 0; }));
}

TEST(WebSocketSessionTest, ShutdownClosesWith1001OnceTheQueuedAnswersAreWritten) {
    SessionHarness harness(sessionConfig());
    std::shared_ptr<TestSession> session;
    const auto client = harness.connect(&session);
    session->sendFrame(R"({"type": "frame", "id": 1})", jpegOf(20000, 7));
    session->shutdown();
    std::vector<Received> before;
    EXPECT_EQ(harness.readUntilClosed(*client, &before), websocket::close_code::going_away);
    ASSERT_EQ(before.size(), 2u);
    EXPECT_EQ(before[0].json()["id"], 1);
    EXPECT_TRUE(before[1].binary);
    EXPECT_EQ(before[1].data.size(), 20000u);
}

TEST(WebSocketSessionTest, AnIdleClientIsClosedWith1000) {
    ServerConfig config = sessionConfig();
    config.idleTimeout = std::chrono::seconds(1);
    SessionHarness harness(config);
    const auto client = harness.connect();
    const auto start = std::chrono::steady_clock::now();
    EXPECT_EQ(harness.readUntilClosed(*client), websocket::close_code::normal);
    EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(900));
    EXPECT_EQ(std::string(client->reason().reason.c_str()), "idle: nothing received for 1 s");
}

TEST(WebSocketSessionTest, OverTheConnectionCapTheNewSessionIsClosedWith1013) {
    ServerConfig config = sessionConfig();
    config.maxConnections = 1;
    SessionHarness harness(config);
    const auto first = harness.connect();
    const auto second = harness.connect();
    EXPECT_EQ(harness.readUntilClosed(*second), websocket::close_code::try_again_later);
    // The first one is still served.
    harness.write(*first, R"({"type": "hello"})");
    EXPECT_EQ(harness.read(*first).json()["type"], "welcome");
}

TEST(WebSocketSessionTest, TheUrlNamesItsTourStrictly) {
    const auto id = [](std::string_view target) {
        const auto result = tourFromTarget(target);
        return std::holds_alternative<std::string>(result)
                   ? std::get<std::string>(result)
                   : "error: " + std::get<ProtocolError>(result).message;
    };
    EXPECT_EQ(id("/ws"), "");
    EXPECT_EQ(id("/ws?"), "");
    EXPECT_EQ(id("/ws?other=1"), "");
    EXPECT_EQ(id("/ws?tour=5f0c1e9a77d2b3c4"), "5f0c1e9a77d2b3c4");
    EXPECT_EQ(id("/ws?x=1&tour=5f0c1e9a77d2b3c4&y"), "5f0c1e9a77d2b3c4");
    // nginx's $arg_tour matches the name case-insensitively: so does the server.
    EXPECT_EQ(id("/ws?TOUR=5f0c1e9a77d2b3c4"), "5f0c1e9a77d2b3c4");
    for (const char* bad :
         {"/ws?tour=", "/ws?tour", "/ws?tour=5F0C1E9A77D2B3C4", "/ws?tour=5f0c1e9a77d2b3c",
          "/ws?tour=5f0c1e9a77d2b3c4a", "/ws?tour=5f0c1e9a77d2b3g4", "/ws?tour=%35f0c1e9a77d2b3c4",
          "/ws?tour=5f0c1e9a77d2b3c4&tour=5f0c1e9a77d2b3c4"}) {
        const auto result = tourFromTarget(bad);
        ASSERT_TRUE(std::holds_alternative<ProtocolError>(result)) << bad;
        EXPECT_EQ(std::get<ProtocolError>(result).code, ErrorCode::OutOfRange) << bad;
    }
    EXPECT_NE(id("/ws?tour=abc").find("16 hex digits"), std::string::npos);
    EXPECT_NE(id("/ws?tour=a&Tour=b").find("twice"), std::string::npos);
}

TEST(WebSocketSessionTest, ATourIdIsTheSha256OfItsKey) {
    // FIPS 180-4's examples: one block, two blocks of padding, and a million bytes.
    EXPECT_EQ(sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    EXPECT_EQ(sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    EXPECT_EQ(sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
              "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    EXPECT_EQ(sha256Hex(std::string(1000000, 'a')),
              "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
    EXPECT_EQ(tourIdOfKey("abc"), "ba7816bf8f01cfea");
}

TEST(WebSocketSessionTest, AStartPresentsTheUrlsTourWithItsKeyOnly) {
    SessionHarness harness(sessionConfig());
    const std::string key = "0123456789abcdef0123456789abcdef";
    const std::string id = tourIdOfKey(key);
    const std::string target = "/ws?tour=" + id;
    const auto presenter = harness.connect(nullptr, target);
    harness.write(*presenter, R"({"type": "tour", "action": "start", "key": ")" + key + R"("})");
    const nlohmann::json started = harness.read(*presenter).json();
    EXPECT_EQ(started["action"], "started");
    EXPECT_EQ(started["tour"], id);

    // Another connection with the same id cannot present it without the
    // key, but can watch it.
    const auto other = harness.connect(nullptr, target);
    for (const std::string start :
         {R"({"type": "tour", "action": "start"})",
          R"({"type": "tour", "action": "start", "key": "ffffffffffffffffffffffffffffffff"})"}) {
        harness.write(*other, start);
        const nlohmann::json refused = harness.read(*other).json();
        EXPECT_EQ(refused["type"], "error");
        EXPECT_EQ(refused["code"], "bad_key");
        EXPECT_NE(refused["message"].get<std::string>().find(id), std::string::npos);
    }
    harness.write(*other, R"({"type": "tour", "action": "join", "tour": ")" + id + R"("})");
    const nlohmann::json joined = harness.read(*other).json();
    EXPECT_EQ(joined["action"], "joined");
    EXPECT_EQ(joined["viewers"], 1);

    // Without an id in the URL a start makes one up, as before.
    const auto plain = harness.connect();
    harness.write(*plain, R"({"type": "tour", "action": "start"})");
    const nlohmann::json random = harness.read(*plain).json();
    EXPECT_EQ(random["action"], "started");
    EXPECT_TRUE(isTourId(random["tour"].get<std::string>())) << random;
    EXPECT_NE(random["tour"], id);
}

TEST(WebSocketSessionTest, ABadTourInTheUrlIsSaidThenClosedWith1008) {
    SessionHarness harness(sessionConfig());
    const auto client = harness.connect(nullptr, "/ws?tour=not-an-id");
    std::vector<Received> before;
    EXPECT_EQ(harness.readUntilClosed(*client, &before), websocket::close_code::policy_error);
    ASSERT_EQ(before.size(), 1u);
    EXPECT_EQ(before[0].json()["code"], "out_of_range");
    EXPECT_NE(before[0].json()["message"].get<std::string>().find("not-an-id"), std::string::npos);
    EXPECT_EQ(harness.state().sessionCount(), 0u);
}

} // namespace
