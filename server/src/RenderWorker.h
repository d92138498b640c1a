#pragma once
// One render worker: a GL thread that owns an EGL context on one device, its
// own GPU copy of the cell and a ring of pixel-buffer objects, and an encoder
// thread that turns read-back frames into JPEG straight from the mapped
// buffers, so the GL thread renders the next frame while the last one is
// encoded.

#include "RenderService.h"

#include <marion/core/PixelReadback.h>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>

namespace marion::server {

class RenderWorker {
public:
    // `onDone` is called once per queued mailbox entry when its render has
    // been answered (delivered, failed or skipped).
    RenderWorker(int index, int device, const RenderServiceConfig& config,
                 std::shared_ptr<const CellData> cell, Metrics& metrics,
                 std::function<void(int)> onDone);
    ~RenderWorker();
    RenderWorker(const RenderWorker&) = delete;
    RenderWorker& operator=(const RenderWorker&) = delete;

    void push(std::shared_ptr<RenderMailbox> mailbox);
    void reload(std::shared_ptr<const CellData> cell);
    // Finishes the frame in hand, answers the waiting ones with
    // shutting_down, and joins both threads.
    void stop();

    [[nodiscard]] bool ready() const noexcept { return mReady.load(); }
    [[nodiscard]] bool failed() const noexcept { return mFailed.load(); }
    // Everything but load, which the dispatcher knows.
    [[nodiscard]] WorkerStatus status() const;

private:
    struct EncodeJob;
    struct GlState;

    void glMain();
    void encoderMain();
    void renderOne(GlState& gl, RenderJob job, const std::shared_ptr<FrameSink>& sink);
    void fail(const std::shared_ptr<FrameSink>& sink, const ProtocolError& error);

    const int mIndex;
    const int mDevice;
    const RenderServiceConfig& mConfig;
    Metrics& mMetrics;
    std::function<void(int)> mOnDone;

    // The GL thread's inbox: mailboxes to serve, read-back slots the encoder
    // has finished with, a cell to swap to, and the stop flag.
    mutable std::mutex mMutex;
    std::condition_variable mWake;
    std::deque<std::shared_ptr<RenderMailbox>> mQueue;
    std::vector<PixelReadback::Ticket> mReleased;
    std::shared_ptr<const CellData> mCell;
    std::shared_ptr<const CellData> mPendingCell;
    bool mStopping = false;
    std::string mDeviceName;
    std::string mError;
    double mWarmupMs = 0.0;
    std::optional<Camera> mFraming;

    // The encoder thread's queue.
    std::mutex mEncodeMutex;
    std::condition_variable mEncodeWake;
    std::deque<std::unique_ptr<EncodeJob>> mEncodeQueue;
    bool mEncoderStopping = false;

    std::atomic<bool> mReady{false};
    std::atomic<bool> mFailed{false};
    std::atomic<std::uint64_t> mFrames{0};
    std::atomic<std::uint64_t> mErrors{0};

    std::thread mEncoderThread;
    std::thread mGlThread;
};

} // namespace marion::server
