#pragma once
// The definitions of BasicWebSocketSession (WebSocketSession.h), for an
// explicit instantiation: WebSocketSession.cpp's over beast::tcp_stream, a
// test's over beast::test::stream. What differs between transports is
// asked of the transport's type, not of a flag.

#include "WebSocketSession.h"

#include <boost/asio/bind_executor.hpp>
#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>
#include <spdlog/spdlog.h>

namespace marion::server {

namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace net = boost::asio;

template <class NextLayer>
BasicWebSocketSession<NextLayer>::BasicWebSocketSession(NextLayer transport, ServerState& state)
    : mSocket(std::move(transport))
    , mState(state)
    , mIdleTimer(mSocket.get_executor())
    , mCloseTimer(mSocket.get_executor())
    , mOutgoing(state.config.maxPendingBytes)
    , mRateLimit(state.config.maxRenderRate, std::chrono::steady_clock::now()) {}

template <class NextLayer> BasicWebSocketSession<NextLayer>::~BasicWebSocketSession() = default;

template <class NextLayer>
std::shared_ptr<BasicWebSocketSession<NextLayer>> BasicWebSocketSession<NextLayer>::sharedThis() {
    return std::static_pointer_cast<BasicWebSocketSession>(shared_from_this());
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::start(
    beast::http::request<beast::http::string_body> request) {
    mMailbox = std::make_shared<RenderMailbox>(std::weak_ptr<FrameSink>(sharedThis()));
    auto urlTour =
        tourFromTarget(std::string_view(request.target().data(), request.target().size()));
    if (auto* error = std::get_if<ProtocolError>(&urlTour)) {
        mUrlTourError = std::move(*error);
    } else {
        mUrlTour = std::move(std::get<std::string>(urlTour));
    }
    // A TCP transport's own timeout is off: the handshake timeout and the
    // idle timer below end a connection, each saying why.
    if constexpr (requires { beast::get_lowest_layer(mSocket).expires_never(); }) {
        beast::get_lowest_layer(mSocket).expires_never();
    }
    websocket::stream_base::timeout timeouts{};
    timeouts.handshake_timeout = std::chrono::seconds(30);
    timeouts.idle_timeout = websocket::stream_base::none(); // our own idle timer says why
    timeouts.keep_alive_pings = false;
    mSocket.set_option(timeouts);
    mSocket.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& res) { res.set(beast::http::field::server, "marion"); }));
    mSocket.read_message_max(mState.config.maxMessageBytes);
    mSocket.auto_fragment(false);
    mSocket.async_accept(request,
                         beast::bind_front_handler(&BasicWebSocketSession::onAccept, sharedThis()));
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::onAccept(beast::error_code error) {
    if (error) {
        spdlog::debug("WebSocket handshake failed: {}", error.message());
        return;
    }
    if (mState.draining.load()) {
        closeWith(websocket::close_code::going_away, "the server is shutting down");
        return;
    }
    if (mState.sessionCount() >= mState.config.maxConnections) {
        closeWith(websocket::close_code::try_again_later,
                  "connection limit reached (" + std::to_string(mState.config.maxConnections) +
                      " open); try again later");
        return;
    }
    if (mUrlTourError) {
        // Said as an error (a client reading messages sees why), then closed:
        // the id chose the instance a proxy sent this connection to, so any
        // other would be the wrong place (docs/protocol.md).
        mState.metrics.countError(mUrlTourError->code);
        mCloseAfterWrites =
            websocket::close_reason(websocket::close_code::policy_error, "bad ?tour= in the URL");
        reply(errorJson(*mUrlTourError));
        return;
    }
    mState.addSession(this, sharedThis());
    mRegistered = true;
    mState.metrics.connectionsTotal.fetch_add(1);
    mState.metrics.connections.fetch_add(1);
    armIdleTimer();
    read();
}

template <class NextLayer> void BasicWebSocketSession<NextLayer>::armIdleTimer() {
    mIdleTimer.expires_after(mState.config.idleTimeout);
    mIdleTimer.async_wait([self = sharedThis()](beast::error_code error) {
        if (error || self->mClosing) {
            return; // re-armed or closing
        }
        self->closeWith(websocket::close_code::normal,
                        "idle: nothing received for " +
                            std::to_string(self->mState.config.idleTimeout.count()) + " s");
    });
}

template <class NextLayer> void BasicWebSocketSession<NextLayer>::read() {
    mSocket.async_read(mBuffer,
                       beast::bind_front_handler(&BasicWebSocketSession::onRead, sharedThis()));
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::onRead(beast::error_code error, std::size_t) {
    if (error) {
        // Closed by the client, by us (then the close frame was exchanged),
        // too big (Beast has sent 1009) or a broken connection.
        if (error == websocket::error::message_too_big) {
            spdlog::debug("WebSocket message over {} bytes: closed with 1009",
                          mState.config.maxMessageBytes);
        }
        finish();
        return;
    }
    if (!mClosing) {
        armIdleTimer();
    }
    if (!mSocket.got_text()) {
        mState.metrics.countError(ErrorCode::BadType);
        reply(errorJson({std::nullopt, ErrorCode::BadType,
                         "binary messages are not part of the protocol; send JSON text"}));
    } else {
        const auto data = mBuffer.cdata();
        handleText(std::string_view(static_cast<const char*>(data.data()), data.size()));
    }
    mBuffer.consume(mBuffer.size());
    read();
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::handleText(std::string_view text) {
    const std::shared_ptr<const Dataset> dataset = mState.dataset();
    ClientMessage message = parseClientMessage(text, dataset->schema, mState.limits);
    if (auto* error = std::get_if<ProtocolError>(&message)) {
        mState.metrics.countError(error->code);
        reply(errorJson(*error));
    } else if (const auto* hello = std::get_if<HelloMessage>(&message)) {
        handleHello(*hello);
    } else if (const auto* tour = std::get_if<TourMessage>(&message)) {
        handleTour(*tour);
    } else {
        handleRender(std::move(std::get<RenderMessage>(message)));
    }
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::handleHello(const HelloMessage& message) {
    CodecChoice choice = chooseCodec(message, mState.h264.has_value());
    std::shared_ptr<VideoStream> video;
    if (choice.codec == FrameCodec::H264) {
        // A new stream for every hello: a client says hello again when it
        // starts a new decoder, which needs an IDR first.
        try {
            video = std::make_shared<VideoStream>(*mState.h264);
        } catch (const std::exception& error) {
            choice.codec = FrameCodec::Jpeg;
            choice.warnings.push_back(std::string("h264 could not start: ") + error.what());
        }
    }
    mCodec = choice.codec;
    {
        const std::lock_guard lock(mVideoMutex);
        mVideo = std::move(video);
    }
    reply(mState.welcomeJson(choice));
}

template <class NextLayer>
std::shared_ptr<VideoStream> BasicWebSocketSession<NextLayer>::videoStream() {
    const std::lock_guard lock(mVideoMutex);
    return mVideo;
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::handleTour(const TourMessage& message) {
    const auto refuse = [this](ErrorCode code, std::string why) {
        mState.metrics.countError(code);
        reply(errorJson({std::nullopt, code, std::move(why)}));
    };
    switch (message.action) {
    case TourMessage::Action::Start:
        if (mTourRole == TourRole::Viewing) {
            refuse(ErrorCode::InTour, "this connection watches tour " + mTour +
                                          "; leave it ({\"type\":\"tour\",\"action\":\"leave\"}) "
                                          "before presenting one");
            return;
        }
        if (mTourRole == TourRole::Presenting) {
            // A second start (a keep-alive) answers the same id; the count of
            // a tour already running comes with "viewers" messages.
            reply(TourRegistry::message("started", mTour));
            return;
        }
        {
            // The URL's tour needs its key: whoever knows only the id (every
            // viewer) must not present it where it is not running.
            std::string wanted = mUrlTour;
            if (!message.key.empty()) {
                std::string derived = tourIdOfKey(message.key);
                if (!wanted.empty() && derived != wanted) {
                    refuse(ErrorCode::BadKey,
                           "the key is not tour " + wanted +
                               "'s (the URL's ?tour=): a tour's id is the first 16 hex digits of "
                               "the SHA-256 of its key");
                    return;
                }
                wanted = std::move(derived);
            } else if (!wanted.empty()) {
                refuse(ErrorCode::BadKey,
                       "starting tour " + wanted +
                           " (the URL's ?tour=) needs its key: {\"type\":\"tour\",\"action\":"
                           "\"start\",\"key\":...} with the id the first 16 hex digits of the "
                           "key's SHA-256");
                return;
            }
            TourStart started = mState.tours.start(sharedThis(), wanted, !message.key.empty());
            if (started.outcome == TourStart::Outcome::Taken) {
                refuse(ErrorCode::TourTaken,
                       "tour " + started.id +
                           " is presented by another connection; present under another id");
                return;
            }
            if (started.previous) {
                // Its key was sent from here: the old connection (a page
                // reloaded, a network that changed) presents it no more.
                started.previous->sendTourText(TourRegistry::message(
                    "ended", started.id, std::nullopt,
                    "the tour is presented from another connection, with its key"));
            }
            mTour = std::move(started.id);
            mTourRole = TourRole::Presenting;
            mPresenting.store(true);
            reply(TourRegistry::message("started", mTour, started.viewers));
        }
        return;
    case TourMessage::Action::Join: {
        if (mTourRole == TourRole::Presenting) {
            refuse(ErrorCode::InTour, "this connection presents tour " + mTour +
                                          "; leave it (which ends it) before joining another");
            return;
        }
        if (mTourRole == TourRole::Viewing) {
            if (mTour == message.tour) {
                // Again: a keep-alive, or a decoder that lost its place.
                if (message.keyframe && mTourChain.video()) {
                    mTourChain.restart();
                    mState.tours.requestKeyframe(mTour);
                }
                reply(TourRegistry::message("joined", mTour));
                return;
            }
            leaveTour({}, false);
        }
        // The answer first: the tour's last frame may follow at once.
        mTourChain = TourChain();
        const auto joined = mState.tours.join(
            message.tour, sharedThis(),
            mCodec == FrameCodec::H264 ? tourVideoFactory() : TourRegistry::VideoFactory{});
        if (!joined) {
            refuse(ErrorCode::UnknownTour,
                   "no tour \"" + message.tour.substr(0, 64) +
                       "\" is being presented (it ended, or the id is wrong)");
            return;
        }
        mTour = message.tour;
        mTourRole = TourRole::Viewing;
        mTourChain = TourChain(joined->video);
        reply(TourRegistry::message("joined", mTour, joined->viewers));
        return;
    }
    case TourMessage::Action::Leave:
        if (mTourRole == TourRole::None) {
            reply(TourRegistry::message("left", {}));
            return;
        }
        {
            const bool presenting = mTourRole == TourRole::Presenting;
            const std::string tour = mTour;
            leaveTour("the presenter ended the tour", false);
            reply(TourRegistry::message(presenting ? "ended" : "left", tour));
        }
        return;
    }
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::leaveTour(const std::string& reason, bool lost) {
    if (mTourRole == TourRole::Presenting) {
        mPresenting.store(false);
        // A lost connection (not a leave) leaves a keyed tour waiting for
        // its presenter, unless the server stops: then its viewers are
        // closed with 1001 too.
        const bool waits =
            lost && !mState.draining.load() &&
            mState.tours.suspend(this, std::chrono::duration<double>(mState.config.tourGrace),
                                 mSocket.get_executor());
        if (!waits) {
            (void)mState.tours.end(this, reason);
        }
    } else if (mTourRole == TourRole::Viewing) {
        mState.tours.leave(mTour, this);
    }
    mTourRole = TourRole::None;
    mTour.clear();
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::handleRender(RenderMessage message) {
    mState.metrics.renderRequests.fetch_add(1, std::memory_order_relaxed);
    const std::uint64_t id = message.id;
    std::optional<ProtocolError> error;
    if (mTourRole == TourRole::Viewing) {
        error = ProtocolError{id, ErrorCode::InTour,
                              "this connection watches tour " + mTour +
                                  " and gets its frames; leave the tour to render your own views"};
    } else if (!mRateLimit.take(std::chrono::steady_clock::now())) {
        error = ProtocolError{id, ErrorCode::RateLimited,
                              "more than " +
                                  std::to_string(static_cast<int>(mState.config.maxRenderRate)) +
                                  " renders per second on this connection"};
    } else if (mState.draining.load()) {
        error = ProtocolError{id, ErrorCode::ShuttingDown,
                              "the server is shutting down and takes no more renders"};
    } else if (message.codec == FrameCodec::H264 && mCodec != FrameCodec::H264) {
        error = ProtocolError{id, ErrorCode::OutOfRange,
                              "render.codec \"h264\" needs a hello whose codecs name h264 "
                              "first, on a server that sends it (the welcome's codecs)"};
    } else if (auto unresolved = resolveView(message, mState.views().get())) {
        error = std::move(unresolved);
    } else if (const auto service = mState.service()) {
        // A tour's viewers take the presenter's frames as they are: JPEG,
        // which each decodes on its own, however late it joined.
        message.codec =
            mTourRole == TourRole::Presenting ? FrameCodec::Jpeg : message.codec.value_or(mCodec);
        if (message.keyframe && message.codec == FrameCodec::H264) {
            if (const auto video = videoStream()) {
                video->requestKeyframe();
            }
        }
        SubmitResult result =
            service->submit(mMailbox, {std::move(message), std::chrono::steady_clock::now(), {}});
        if (result.replaced) {
            reply(droppedJson(*result.replaced, id));
        }
        if (result.cached) {
            deliverFrame(frameJson(result.cached->info), std::move(result.cached->jpeg));
        }
        error = std::move(result.error);
    } else {
        error = ProtocolError{id, ErrorCode::NotReady,
                              "the server is still loading its data; try again when /readyz "
                              "answers 200"};
    }
    if (error) {
        mState.metrics.countError(error->code);
        reply(errorJson(*error));
    }
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::sendFrame(std::string header, SharedJpeg jpeg) {
    net::post(mSocket.get_executor(),
              [self = sharedThis(), header = std::move(header), jpeg = std::move(jpeg)]() mutable {
                  self->deliverFrame(std::move(header), std::move(jpeg));
              });
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::sendVideoFrame(std::string header, SharedJpeg unit) {
    // The connection's own stream: never a tour's (a presenter's renders
    // are JPEG; this one was asked for before the tour started).
    net::post(mSocket.get_executor(),
              [self = sharedThis(), header = std::move(header), unit = std::move(unit)]() mutable {
                  self->deliverFrame(std::move(header), std::move(unit), false);
              });
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::sendPresentedFrame(std::string header, SharedJpeg jpeg,
                                                          TourUnit unit) {
    net::post(mSocket.get_executor(), [self = sharedThis(), header = std::move(header),
                                       jpeg = std::move(jpeg), unit = std::move(unit)]() mutable {
        const TourRegistry::Unit tourUnit{std::move(unit.header), std::move(unit.bytes),
                                          unit.keyframe};
        self->deliverFrame(std::move(header), std::move(jpeg), true, &tourUnit);
    });
}

template <class NextLayer>
std::shared_ptr<VideoStream> BasicWebSocketSession<NextLayer>::tourVideoStream() {
    return mPresenting.load() ? mState.tours.videoOf(this) : nullptr;
}

template <class NextLayer>
TourRegistry::VideoFactory BasicWebSocketSession<NextLayer>::tourVideoFactory() const {
    return [&state = mState] {
        return std::make_shared<VideoStream>(*state.h264);
    };
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::deliverFrame(std::string header, SharedJpeg picture,
                                                    bool presentable,
                                                    const TourRegistry::Unit* unit) {
    if (presentable && mPresenting.load()) {
        mState.tours.present(this, header, picture, unit);
    }
    // Both in one step on the strand: nothing can come between them.
    enqueue({false, std::move(header), {}});
    enqueue({true, {}, std::move(picture)});
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::showTourFrame(const TourFrame& frame) {
    net::post(mSocket.get_executor(), [self = sharedThis(), frame]() mutable {
        if (self->mTourRole != TourRole::Viewing || self->mClosing || self->mFinished) {
            return;
        }
        // The unsent tour frame, if one waits behind what is being written,
        // is replaced: a slow viewer skips frames, it never queues them.
        const std::size_t inFlight = self->mWriting ? 1 : 0;
        const TourChain::Choice choice =
            self->mTourChain.take(frame, self->mOutgoing.hasUnsentTourFrame(inFlight));
        if (choice.requestKeyframe) {
            self->mState.tours.requestKeyframe(self->mTour);
        }
        std::string header = choice.unit ? *frame.unitHeader : *frame.header;
        SharedJpeg picture = choice.unit ? std::move(frame.unit) : std::move(frame.jpeg);
        switch (self->mOutgoing.pushTourFrame(std::move(header), std::move(picture), inFlight)) {
        case OutgoingQueue::TourPush::Replaced:
            self->mState.metrics.tourFramesSkipped.fetch_add(1);
            break;
        case OutgoingQueue::TourPush::Queued:
            self->writeIfIdle();
            break;
        case OutgoingQueue::TourPush::OverBudget:
            self->closeNotReading();
            break;
        }
    });
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::sendTourText(std::string message) {
    net::post(mSocket.get_executor(),
              [self = sharedThis(), message = std::move(message)]() mutable {
                  // "ended": the tour this connection watched, or presented
                  // until another connection took it over, is over.
                  if (self->mTourRole != TourRole::None &&
                      message.find("\"action\":\"ended\"") != std::string::npos &&
                      message.find("\"tour\":\"" + self->mTour + "\"") != std::string::npos) {
                      self->mTourRole = TourRole::None;
                      self->mTour.clear();
                      self->mPresenting.store(false);
                  }
                  self->enqueue({false, std::move(message), {}});
              });
}

template <class NextLayer> void BasicWebSocketSession<NextLayer>::sendText(std::string message) {
    net::post(mSocket.get_executor(),
              [self = sharedThis(), message = std::move(message)]() mutable {
                  self->enqueue({false, std::move(message), {}});
              });
}

template <class NextLayer> void BasicWebSocketSession<NextLayer>::reply(std::string text) {
    enqueue({false, std::move(text), {}});
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::enqueue(OutgoingQueue::Message message) {
    if (mClosing || mFinished) {
        return;
    }
    if (!mOutgoing.push(std::move(message))) {
        closeNotReading();
        return;
    }
    writeIfIdle();
}

template <class NextLayer> void BasicWebSocketSession<NextLayer>::writeIfIdle() {
    if (!mWriting) {
        writeNext();
    }
}

template <class NextLayer> void BasicWebSocketSession<NextLayer>::closeNotReading() {
    spdlog::info("closing a WebSocket that does not read its frames ({} bytes unsent)",
                 mOutgoing.bytes());
    closeWith(websocket::close_code::policy_error, "the client does not read: more than " +
                                                       std::to_string(mOutgoing.maxBytes()) +
                                                       " bytes wait to be sent");
}

template <class NextLayer> void BasicWebSocketSession<NextLayer>::writeNext() {
    if (mOutgoing.empty()) {
        mWriting = false;
        if (mCloseAfterWrites) {
            const websocket::close_reason reason = *mCloseAfterWrites;
            mCloseAfterWrites.reset();
            closeWith(static_cast<websocket::close_code>(reason.code),
                      std::string(reason.reason.c_str()));
        }
        return;
    }
    mWriting = true;
    const OutgoingQueue::Message& next = mOutgoing.front();
    mSocket.binary(next.binary);
    const net::const_buffer buffer =
        next.binary ? net::buffer(*next.bytes) : net::buffer(next.text);
    mSocket.async_write(buffer,
                        beast::bind_front_handler(&BasicWebSocketSession::onWrite, sharedThis()));
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::onWrite(beast::error_code error, std::size_t) {
    if (error) {
        mWriting = false;
        finish();
        return;
    }
    mOutgoing.pop();
    writeNext();
}

template <class NextLayer> void BasicWebSocketSession<NextLayer>::shutdown() {
    net::post(mSocket.get_executor(), [self = sharedThis()] {
        if (self->mClosing) {
            return;
        }
        if (self->mWriting) {
            self->mCloseAfterWrites =
                websocket::close_reason(websocket::close_code::going_away, "server shutting down");
        } else {
            self->closeWith(websocket::close_code::going_away, "server shutting down");
        }
    });
}

template <class NextLayer>
void BasicWebSocketSession<NextLayer>::closeWith(websocket::close_code code, std::string reason) {
    if (mClosing) {
        return;
    }
    mClosing = true;
    mIdleTimer.cancel();
    // Close reasons are at most 123 bytes.
    if (reason.size() > 123) {
        reason.resize(123);
    }
    // A client that does not read never completes the handshake: the socket
    // is shut after a grace period.
    mCloseTimer.expires_after(CLOSE_GRACE);
    mCloseTimer.async_wait([self = sharedThis()](beast::error_code error) {
        if (!error) {
            auto& transport = beast::get_lowest_layer(self->mSocket);
            if constexpr (requires { transport.socket(); }) {
                beast::error_code ignored;
                transport.socket().shutdown(net::ip::tcp::socket::shutdown_both, ignored);
            }
            transport.close();
        }
    });
    mSocket.async_close(websocket::close_reason(code, reason),
                        [self = sharedThis()](beast::error_code) {
                            self->mCloseTimer.cancel();
                            self->finish();
                        });
}

template <class NextLayer> void BasicWebSocketSession<NextLayer>::finish() {
    if (mFinished) {
        return;
    }
    mFinished = true;
    mIdleTimer.cancel();
    leaveTour("the presenter left", true);
    // The queue stays: a write in progress still reads its front.
    if (mRegistered) {
        mState.metrics.connections.fetch_sub(1);
        mState.removeSession(this);
    }
}

} // namespace marion::server
