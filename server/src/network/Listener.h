#pragma once
// The listening socket (Beast's listener): bound once, then accepting one
// connection at a time into an HttpSession on a strand of its own.

#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core/error.hpp>

#include <chrono>
#include <cstdint>
#include <string>

namespace marion::server {

struct ServerState;

class Listener {
public:
    explicit Listener(ServerState& state);

    // Opens, binds and listens on host:port (0: a free port) and returns the
    // URL clients reach it at. Throws ConfigError for a host that is not an
    // IP address and Error when the port cannot be had.
    std::string listen(const std::string& host, std::uint16_t port);
    // Starts accepting; a failed accept (out of descriptors: EMFILE) is
    // retried after a pause and warned about at most every 10 s.
    void start();
    // Stops accepting; from any thread.
    void close();

private:
    void accept();
    void acceptFailed(const boost::beast::error_code& error);

    ServerState& mState;
    boost::asio::ip::tcp::acceptor mAcceptor;
    // Accept errors since the last warning, and when it was (one accept is
    // outstanding at a time, so only its handler touches these).
    std::uint64_t mFailures = 0;
    std::chrono::steady_clock::time_point mLastWarning{};
};

} // namespace marion::server
