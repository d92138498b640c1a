#include "HttpSession.h"
#include "Listener.h"
#include "ServerState.h"

#include <marion/core/Error.h>

#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <spdlog/spdlog.h>

#include <memory>
#include <netinet/tcp.h>

namespace marion::server {

namespace net = boost::asio;
using tcp = net::ip::tcp;

namespace {

// After a failed accept the next one waits this long: out of descriptors
// (EMFILE), the connection stays queued and would fail again at once, and an
// accept loop without a pause spins a core and floods the log.
constexpr auto ACCEPT_RETRY = std::chrono::milliseconds(100);

} // namespace

Listener::Listener(ServerState& state)
    : mState(state)
    , mAcceptor(net::make_strand(state.io)) {}

std::string Listener::listen(const std::string& host, std::uint16_t port) {
    boost::beast::error_code error;
    const auto address = net::ip::make_address(host, error);
    if (error) {
        throw ConfigError("--host \"" + host + "\" is not an IP address: " + error.message());
    }
    const tcp::endpoint endpoint(address, port);
    mAcceptor.open(endpoint.protocol(), error);
    if (!error) {
        mAcceptor.set_option(net::socket_base::reuse_address(true), error);
    }
    if (!error) {
        mAcceptor.bind(endpoint, error);
    }
    if (!error) {
        mAcceptor.listen(net::socket_base::max_listen_connections, error);
    }
    if (error) {
        throw Error("cannot listen on " + host + ":" + std::to_string(port) + ": " +
                    error.message());
    }
    const tcp::endpoint bound = mAcceptor.local_endpoint();
    const std::string shown = bound.address().is_v6() ? "[" + bound.address().to_string() + "]"
                                                      : bound.address().to_string();
    return "http://" + shown + ":" + std::to_string(bound.port());
}

void Listener::start() {
    accept();
}

void Listener::close() {
    net::post(mAcceptor.get_executor(), [this] {
        boost::beast::error_code ignored;
        mAcceptor.close(ignored);
    });
}

void Listener::accept() {
    mAcceptor.async_accept(
        net::make_strand(mState.io), [this](boost::beast::error_code error, tcp::socket socket) {
            if (!mAcceptor.is_open()) {
                return; // stopping
            }
            if (error) {
                if (error != net::error::operation_aborted) {
                    acceptFailed(error);
                    return;
                }
            } else {
                // Small messages (a frame's header before its JPEG) go out at
                // once instead of waiting for the client's ACK (Nagle).
                boost::beast::error_code ignored;
                socket.set_option(tcp::no_delay(true), ignored);
#ifdef TCP_NOTSENT_LOWAT
                // A slow client's backlog stays in the server's queue, where
                // newer frames replace stale ones, not in the kernel's send
                // buffer, which would hold megabytes of them.
                if (mState.config.tcpUnsentBytes > 0) {
                    socket.set_option(
                        net::detail::socket_option::integer<IPPROTO_TCP, TCP_NOTSENT_LOWAT>(
                            static_cast<int>(mState.config.tcpUnsentBytes)),
                        ignored);
                }
#endif
                std::make_shared<HttpSession>(std::move(socket), mState)->start();
            }
            accept();
        });
}

void Listener::acceptFailed(const boost::beast::error_code& error) {
    ++mFailures;
    const auto now = std::chrono::steady_clock::now();
    if (now - mLastWarning >= std::chrono::seconds(10)) {
        spdlog::warn("accept failed: {} ({} time(s) in the last 10 s; retrying every {} ms){}",
                     error.message(), mFailures, ACCEPT_RETRY.count(),
                     error == net::error::no_descriptors
                         ? "; raise the open-files limit (ulimit -n) or lower --max-connections"
                         : "");
        mLastWarning = now;
        mFailures = 0;
    }
    // On the acceptor's strand, so the retry and close() never race.
    auto timer = std::make_shared<net::steady_timer>(mAcceptor.get_executor(), ACCEPT_RETRY);
    timer->async_wait([this, timer](boost::beast::error_code) {
        if (mAcceptor.is_open()) {
            accept();
        }
    });
}

} // namespace marion::server
