#include "HttpRoutes.h"
#include "HttpSession.h"
#include "PresetAuthoring.h"
#include "WebSocketSession.h"

#include <boost/asio/dispatch.hpp>
#include <boost/beast/websocket.hpp>
#include <spdlog/spdlog.h>

#include <variant>

namespace marion::server {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;

namespace {
// The body's deadline, set once its header is in (the header has its own,
// --header-timeout).
constexpr auto BODY_TIMEOUT = std::chrono::seconds(30);
constexpr std::uint32_t MAX_HEADER_BYTES = 16 * 1024;
// The largest body any endpoint takes: an authored preset or story.
constexpr std::uint64_t MAX_BODY_BYTES = PresetAuthoring::MAX_BODY_BYTES;
// What a closing connection still reads and drops (close()).
constexpr auto LINGER_TIMEOUT = std::chrono::seconds(1);
constexpr std::size_t LINGER_BYTES = 1024 * 1024;
} // namespace

HttpSession::HttpSession(net::ip::tcp::socket&& socket, ServerState& state)
    : mStream(std::move(socket))
    , mState(state) {}

void HttpSession::start() {
    net::dispatch(mStream.get_executor(),
                  beast::bind_front_handler(&HttpSession::read, shared_from_this()));
}

// One deadline for the whole header, set once and not moved by the bytes
// that arrive: a client that trickles a header line at a time is closed as
// a silent one is. It counts from the wait for a request (the connection's
// start, or the previous answer), so it is the keep-alive timeout as well.
void HttpSession::read() {
    mParser.emplace();
    mParser->header_limit(MAX_HEADER_BYTES);
    mParser->body_limit(MAX_BODY_BYTES);
    mStream.expires_after(mState.config.headerTimeout);
    http::async_read_header(mStream, mBuffer, *mParser,
                            beast::bind_front_handler(&HttpSession::onHeader, shared_from_this()));
}

void HttpSession::onHeader(beast::error_code error, std::size_t bytes) {
    if (error || mParser->is_done()) {
        onRead(error, bytes);
        return;
    }
    mStream.expires_after(BODY_TIMEOUT);
    http::async_read(mStream, mBuffer, *mParser,
                     beast::bind_front_handler(&HttpSession::onRead, shared_from_this()));
}

void HttpSession::onRead(beast::error_code error, std::size_t) {
    if (error == http::error::end_of_stream || error == beast::error::timeout ||
        error == net::error::operation_aborted || error == net::error::connection_reset) {
        close();
        return;
    }
    if (error) {
        // A malformed or oversized request: say why, then close.
        http::request<http::string_body> request;
        request.version(11);
        request.keep_alive(false);
        const bool tooLarge =
            error == http::error::header_limit || error == http::error::body_limit;
        auto response = textResponse(
            request, tooLarge ? http::status::payload_too_large : http::status::bad_request,
            "bad HTTP request: " + error.message() + "\n");
        response.keep_alive(false);
        send(std::move(response));
        return;
    }
    http::request<http::string_body> request = mParser->release();
    if (beast::websocket::is_upgrade(request)) {
        upgrade(std::move(request));
        return;
    }
    std::visit([this](auto&& response) { send(std::move(response)); }, handleHttp(mState, request));
}

void HttpSession::upgrade(http::request<http::string_body> request) {
    const std::string_view target = toStd(request.target());
    const std::string_view path = target.substr(0, target.find_first_of("?#"));
    if (path != "/ws") {
        auto response =
            textResponse(request, http::status::not_found,
                         "WebSocket connections go to /ws, not " + std::string(path) + "\n");
        response.keep_alive(false);
        send(std::move(response));
        return;
    }
    if (mState.draining.load()) {
        // Refused before the handshake, so a proxy in front (nginx's
        // proxy_next_upstream http_503) hands the client to another instance.
        auto response = textResponse(request, http::status::service_unavailable,
                                     "the server is draining (shutting down) and takes no new "
                                     "connections; connect again\n");
        response.set(http::field::retry_after, "5");
        response.keep_alive(false);
        send(std::move(response));
        return;
    }
    // A browser cannot read this answer's body: the page asks /api/origin
    // why (HttpRoutes.cpp).
    if (const OriginPolicy::Verdict verdict =
            mState.origins.check(originOf(request), requestAddress(request));
        !verdict.allowed) {
        spdlog::debug("WebSocket upgrade refused: {}", verdict.reason);
        auto response = textResponse(request, http::status::forbidden, verdict.reason + "\n");
        response.keep_alive(false);
        send(std::move(response));
        return;
    }
    std::make_shared<TcpWebSocketSession>(beast::tcp_stream(mStream.release_socket()), mState)
        ->start(std::move(request));
}

template <class Body> void HttpSession::send(http::response<Body> response) {
    auto held = std::make_shared<http::response<Body>>(std::move(response));
    mResponse = held;
    http::async_write(mStream, *held,
                      [self = shared_from_this(),
                       keepAlive = held->keep_alive()](beast::error_code error, std::size_t) {
                          self->mResponse.reset();
                          if (error || !keepAlive || self->mState.draining.load()) {
                              self->close();
                              return;
                          }
                          self->read();
                      });
}

void HttpSession::close() {
    beast::error_code ignored;
    mStream.socket().shutdown(net::ip::tcp::socket::shutdown_send, ignored);
    mStream.expires_after(LINGER_TIMEOUT);
    drain();
}

void HttpSession::drain() {
    mStream.async_read_some(net::buffer(mDiscard), [self = shared_from_this()](
                                                       beast::error_code error, std::size_t bytes) {
        self->mDrained += bytes;
        // The end of its stream, the deadline or enough: the session ends and
        // the socket closes.
        if (!error && self->mDrained < LINGER_BYTES) {
            self->drain();
        }
    });
}

} // namespace marion::server
