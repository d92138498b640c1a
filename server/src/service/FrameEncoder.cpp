#include "FrameEncoder.h"

#include <marion/codec/ImageCodec.h>
#include <marion/core/FaultInjection.h>

#include <spdlog/spdlog.h>

#include <chrono>
#include <stdexcept>
#include <utility>

namespace marion::server {

FrameEncoder::FrameEncoder(int threads, int worker, Done done, Waited waited)
    : mThreads(threads)
    , mWorker(worker)
    , mDone(std::move(done))
    , mWaited(std::move(waited))
    , mThread([this](const std::stop_token& stop) { run(stop); }) {}

FrameEncoder::~FrameEncoder() {
    finish();
}

void FrameEncoder::push(std::unique_ptr<EncodeJob> job) {
    {
        const std::lock_guard lock(mMutex);
        mJobs.push_back(std::move(job));
    }
    mWake.notify_one();
}

void FrameEncoder::finish() {
    if (mThread.joinable()) {
        mThread.request_stop();
        mThread.join();
    }
}

void FrameEncoder::run(const std::stop_token& stop) {
    JpegEncoder encoder(mThreads);
    for (;;) {
        std::unique_ptr<EncodeJob> job;
        {
            std::unique_lock lock(mMutex);
            // Asked to stop, it still encodes what is queued.
            if (!mWake.wait(lock, stop, [&] { return !mJobs.empty(); })) {
                return;
            }
            job = std::move(mJobs.front());
            mJobs.pop_front();
        }
        const std::shared_ptr<FrameSink> sink = job->sink.lock();
        EncodedFrame encoded;
        if (sink || !job->cacheKey.empty()) {
            const auto start = std::chrono::steady_clock::now();
            const bool video = sink && job->video;
            // An H.264 frame is a JPEG as well only for those who take one:
            // connections waiting for this render, and the cache when it
            // keeps the frame as a source of warps (docs/protocol.md,
            // "Codecs"). Other H.264 frames are not cached.
            const bool jpeg =
                !video || (!job->cacheKey.empty() &&
                           (job->warp != nullptr || (mWaited && mWaited(job->cacheKey))));
            try {
                if (faults::fire("encode-throw", mWorker)) {
                    throw std::runtime_error("injected fault encode-throw");
                }
                if (jpeg) {
                    // Straight from the mapped pixel-buffer object, bottom-up
                    // rows read upright by the encoder: no copy of the frame.
                    encoder.encode(job->pixels, {.quality = job->quality}, encoded.jpeg);
                }
                if (video) {
                    encoded.video = job->video->encode(job->pixels, job->quality, encoded.order);
                }
            } catch (const std::exception& e) {
                encoded.jpeg.clear();
                encoded.video.reset();
                encoded.error = ProtocolError{
                    job->frame.id, ErrorCode::Internal,
                    std::string(video ? "encoding failed: " : "JPEG encoding failed: ") + e.what()};
            }
            job->frame.encodeMs =
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                    .count();
            if (sink && job->tourVideo && !encoded.jpeg.empty()) {
                // After the presenter's own frame is timed: its encode_ms is
                // its JPEG's; the unit says its own.
                try {
                    encoded.tourVideo =
                        job->tourVideo->encode(job->pixels, job->quality, encoded.tourOrder);
                } catch (const std::exception& e) {
                    // The stream's next frame is an IDR; its viewers get this
                    // one's JPEG.
                    spdlog::warn("worker {}: H.264 encoding of a tour frame failed: {}", mWorker,
                                 e.what());
                }
            }
        }
        mDone(*job, sink, std::move(encoded));
    }
}

} // namespace marion::server
