#pragma once
// A render worker's encoding stage (RenderWorker): a thread that encodes
// frames straight from the mapped pixel-buffer objects they were read back
// into, while the GL thread renders the next frame: as a JPEG (large frames
// cut into strips encoded at once, JpegEncoder), and for a connection that
// takes H.264 as the next access unit of its stream (VideoStream).

#include "FrameCache.h"
#include "Protocol.h"
#include "VideoStream.h"

#include <marion/balancer/Dispatcher.h>
#include <marion/core/Image.h>
#include <marion/gl/PixelReadback.h>

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

namespace marion::server {

class FrameSink;

// A frame read back, waiting for its JPEG, and where the JPEG goes.
struct EncodeJob {
    PixelReadback::Ticket ticket; // the read-back slot holding `pixels`
    balancer::Dispatcher::Ticket dispatch;
    balancer::RequestShape shape;
    ImageView pixels;
    std::weak_ptr<FrameSink> sink; // expired: the client has gone
    FrameInfo frame;
    int quality = 85;
    std::string cacheKey;                   // others wait for this frame (the frame cache)
    bool keep = false;                      // rendered with the state its key names: may be cached
    std::shared_ptr<const WarpSource> warp; // kept with it, for reprojection
    std::optional<double> deadlineMs;       // the render was placed under
    // The connection's H.264 stream when this frame goes to it as H.264.
    std::shared_ptr<VideoStream> video;
    // The stream of the tour the connection presents, when this JPEG frame
    // goes to the tour's H.264 viewers too.
    std::shared_ptr<VideoStream> tourVideo;
};

// What a job was encoded into. With a video unit, `order` holds its
// stream's lock until the unit has been handed to the sink.
struct EncodedFrame {
    std::vector<std::uint8_t> jpeg; // empty: not wanted (or an error)
    std::optional<VideoStream::Unit> video;
    std::unique_lock<std::mutex> order;
    // The tour's unit (a failure leaves it out: the JPEG still goes), and
    // its stream's lock, held alike.
    std::optional<VideoStream::Unit> tourVideo;
    std::unique_lock<std::mutex> tourOrder;
    std::optional<ProtocolError> error;
};

class FrameEncoder {
public:
    // What becomes of a job, called on the encoder thread once its pixels
    // are no longer read: the sink it goes to (null: the client has gone),
    // and what it was encoded into or why not. Not encoded (nothing, no
    // error) when nobody wants it: no sink and no key.
    using Done = std::function<void(EncodeJob&, const std::shared_ptr<FrameSink>&, EncodedFrame)>;
    // Whether another connection waits for the render of a key (the frame
    // cache's single flight): an H.264 frame is then encoded as a JPEG too.
    using Waited = std::function<bool(const std::string&)>;

    // Starts the thread, which encodes each JPEG on `threads` threads;
    // `worker` is the worker's index, for fault injection.
    FrameEncoder(int threads, int worker, Done done, Waited waited);
    // finish()
    ~FrameEncoder();
    FrameEncoder(const FrameEncoder&) = delete;
    FrameEncoder& operator=(const FrameEncoder&) = delete;

    void push(std::unique_ptr<EncodeJob> job);
    // Encodes every job queued, then ends the thread. Idempotent.
    void finish();

private:
    void run(const std::stop_token& stop);

    const int mThreads;
    const int mWorker;
    Done mDone;
    Waited mWaited;
    std::mutex mMutex;
    std::condition_variable_any mWake;
    std::deque<std::unique_ptr<EncodeJob>> mJobs;
    std::jthread mThread; // last: it starts once the rest exists
};

} // namespace marion::server
