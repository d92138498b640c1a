#pragma once
// One TCP connection before (or instead of) a WebSocket: reads HTTP requests
// with size limits and deadlines, answers them through the routes, and hands
// an upgrade on /ws to a WebSocketSession after checking its origin.

#include "ServerState.h"

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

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
    void close();

    boost::beast::tcp_stream mStream;
    ServerState& mState;
    boost::beast::flat_buffer mBuffer;
    std::optional<boost::beast::http::request_parser<boost::beast::http::string_body>> mParser;
    std::shared_ptr<void> mResponse; // the response being written, kept alive until it is
};

} // namespace marion::server
