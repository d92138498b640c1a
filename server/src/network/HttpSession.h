#pragma once
// One TCP connection before (or instead of) a WebSocket: reads HTTP requests
// with size limits and deadlines, answers them through the routes, and hands
// an upgrade on /ws to a WebSocketSession after checking its origin.

#include "ServerState.h"

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <array>
#include <memory>
#include <optional>

namespace marion::server {

class HttpSession : public std::enable_shared_from_this<HttpSession> {
public:
    HttpSession(boost::asio::ip::tcp::socket&& socket, ServerState& state);
    void start();

private:
    void read();
    void onHeader(boost::beast::error_code error, std::size_t bytes);
    void onRead(boost::beast::error_code error, std::size_t bytes);
    void upgrade(boost::beast::http::request<boost::beast::http::string_body> request);
    template <class Body> void send(boost::beast::http::response<Body> response);
    // Ends the connection: our side shut, then what the client still sends
    // (the rest of a body refused unread) read and dropped until it closes
    // its side, for at most a second and LINGER_BYTES, so that closing
    // does not reset the connection under an answer it has not read yet
    // (nginx's lingering_close; a proxy would answer 502 instead).
    void close();
    void drain();

    boost::beast::tcp_stream mStream;
    ServerState& mState;
    boost::beast::flat_buffer mBuffer;
    std::optional<boost::beast::http::request_parser<boost::beast::http::string_body>> mParser;
    std::shared_ptr<void> mResponse; // the response being written, kept alive until it is
    std::array<char, 4096> mDiscard{};
    std::size_t mDrained = 0;
};

} // namespace marion::server
