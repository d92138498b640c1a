#pragma once
// A render worker's JPEG stage (RenderWorker): a thread that encodes frames
// straight from the mapped pixel-buffer objects they were read back into,
// while the GL thread renders the next frame. Large frames are cut into
// strips encoded at once (JpegEncoder).

#include "FrameCache.h"
#include "Protocol.h"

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
};

class FrameEncoder {
public:
    // What becomes of a job, called on the encoder thread once its pixels
    // are no longer read: the sink it goes to (null: the client has gone),
    // and its JPEG or why it has none. Not encoded (no JPEG, no error) when
    // nobody wants it: no sink and no key.
    using Done = std::function<void(EncodeJob&, const std::shared_ptr<FrameSink>&,
                                    std::vector<std::uint8_t>, std::optional<ProtocolError>)>;

    // Starts the thread, which encodes each frame on `threads` threads;
    // `worker` is the worker's index, for fault injection.
    FrameEncoder(int threads, int worker, Done done);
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
    std::mutex mMutex;
    std::condition_variable_any mWake;
    std::deque<std::unique_ptr<EncodeJob>> mJobs;
    std::jthread mThread; // last: it starts once the rest exists
};

} // namespace marion::server
