#pragma once
// One client's WebSocket: reads its messages, answers hello, checks and
// queues renders through its mailbox, and writes answers in order (a frame's
// header and its JPEG back to back). All state lives on the connection's
// strand; workers hand answers over by posting to it.
//
// The session is written once over any transport under the WebSocket stream
// (Beast's NextLayer, as websocket::stream itself is): the server runs it
// over beast::tcp_stream, instantiated in WebSocketSession.cpp, and the
// unit tests run the same code over beast::test::stream by instantiating
// WebSocketSessionImpl.h, which holds the definitions.

#include "OutgoingQueue.h"
#include "RenderService.h"
#include "ServerState.h"
#include "Tours.h"
#include "VideoStream.h"

#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

namespace marion::server {

// The tour a WebSocket URL names, /ws?tour=ID (docs/protocol.md, "Guided
// tours"): ID, or empty when the query names none. An out_of_range error when
// `tour` (its name matched case-insensitively, as nginx's $arg_tour does) is
// not a tour id (isTourId; taken as sent, not percent-decoded) or is given
// more than once. Other parameters are ignored.
[[nodiscard]] std::variant<std::string, ProtocolError> tourFromTarget(std::string_view target);

// A session as the rest of the server holds it: ServerState's registry,
// the tours and the workers see this, whatever the transport.
class WebSocketSession : public FrameSink,
                         public TourViewer,
                         public std::enable_shared_from_this<WebSocketSession> {
public:
    // Graceful stop: once every answer queued so far is written, close with
    // 1001. From any thread.
    virtual void shutdown() = 0;
};

template <class NextLayer> class BasicWebSocketSession final : public WebSocketSession {
public:
    // A session on `transport`, connected but not yet upgraded.
    BasicWebSocketSession(NextLayer transport, ServerState& state);
    ~BasicWebSocketSession() override;

    // Completes the upgrade of `request` and starts reading.
    void start(boost::beast::http::request<boost::beast::http::string_body> request);

    // FrameSink, from any thread.
    void sendFrame(std::string header, SharedJpeg jpeg) override;
    void sendVideoFrame(std::string header, SharedJpeg unit) override;
    void sendPresentedFrame(std::string header, SharedJpeg jpeg, TourUnit unit) override;
    void sendText(std::string message) override;
    [[nodiscard]] std::shared_ptr<VideoStream> videoStream() override;
    [[nodiscard]] std::shared_ptr<VideoStream> tourVideoStream() override;
    // TourViewer, from any thread.
    void showTourFrame(const TourFrame& frame) override;
    void sendTourText(std::string message) override;

    void shutdown() override;

private:
    void onAccept(boost::beast::error_code error);
    void read();
    void onRead(boost::beast::error_code error, std::size_t bytes);
    void handleText(std::string_view text);
    void handleHello(const HelloMessage& message);
    void handleRender(RenderMessage message);
    void handleTour(const TourMessage& message);
    // Leaves the tour this connection watches, or ends the one it presents
    // (`lost`: the connection closed without a leave, so a keyed tour waits
    // for its presenter for --tour-grace instead).
    void leaveTour(const std::string& reason, bool lost);
    // A frame for this connection (rendered or cached): queued, and a JPEG
    // one (`presentable`) shown to the viewers of the tour it presents, with
    // `unit` for its H.264 viewers. On the strand.
    void deliverFrame(std::string header, SharedJpeg picture, bool presentable = true,
                      const TourRegistry::Unit* unit = nullptr);
    // H.264 for the tour's viewers: a stream made for them on this server's
    // settings.
    [[nodiscard]] TourRegistry::VideoFactory tourVideoFactory() const;
    void reply(std::string text); // on the strand
    void enqueue(OutgoingQueue::Message message);
    void writeIfIdle();
    // Closes with 1008: the answers waiting went over --max-pending-bytes.
    void closeNotReading();
    void writeNext();
    void onWrite(boost::beast::error_code error, std::size_t bytes);
    void closeWith(boost::beast::websocket::close_code code, std::string reason);
    void armIdleTimer();
    void finish();
    // shared_from_this() as this class, for the handlers that reach into it.
    [[nodiscard]] std::shared_ptr<BasicWebSocketSession> sharedThis();

    // How long a close handshake may take before the transport is simply
    // shut.
    static constexpr std::chrono::seconds CLOSE_GRACE{5};

    boost::beast::websocket::stream<NextLayer> mSocket;
    ServerState& mState;
    boost::beast::flat_buffer mBuffer;
    boost::asio::steady_timer mIdleTimer;
    boost::asio::steady_timer mCloseTimer;
    std::shared_ptr<RenderMailbox> mMailbox;
    OutgoingQueue mOutgoing;
    bool mWriting = false;
    bool mClosing = false;  // a close was started or is due
    bool mFinished = false; // unregistered
    bool mRegistered = false;
    std::optional<boost::beast::websocket::close_reason> mCloseAfterWrites;
    enum class TourRole : std::uint8_t { None, Presenting, Viewing };
    TourRole mTourRole = TourRole::None;
    std::string mTour;                          // the tour's id while presenting or viewing
    std::string mUrlTour;                       // the URL's ?tour=, the id a start presents
    std::optional<ProtocolError> mUrlTourError; // a bad ?tour=: said, then closed with 1008
    std::atomic<bool> mPresenting{false};       // read by workers' threads
    TourChain mTourChain;                       // while viewing: what it takes of each frame
    RenderRateLimit mRateLimit;
    // The codec the hello chose, and with H.264 the connection's stream
    // (read by workers' threads, under mVideoMutex).
    FrameCodec mCodec = FrameCodec::Jpeg;
    std::mutex mVideoMutex;
    std::shared_ptr<VideoStream> mVideo;
};

// The server's session, over TCP.
using TcpWebSocketSession = BasicWebSocketSession<boost::beast::tcp_stream>;
extern template class BasicWebSocketSession<boost::beast::tcp_stream>;

} // namespace marion::server
