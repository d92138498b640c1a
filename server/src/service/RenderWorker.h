#pragma once
// One render worker: a GL thread that owns an EGL context on one device, its
// own GPU copy of the cell and a ring of pixel-buffer objects, and an encoder
// thread (FrameEncoder) that turns read-back frames into JPEG or H.264
// straight from the mapped buffers, so the GL thread renders the next frame while the last
// one is encoded. The GL thread serves a queue of commands (WorkerCommands.h):
// renders, cost samples, and swaps made at a frame boundary.

#include "FrameEncoder.h"
#include "ReloadResult.h"
#include "RenderService.h"
#include "WorkerCommands.h"

#include <marion/gl/PixelReadback.h>
#include <marion/scene/Scene.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <optional>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

namespace marion::server {

class RenderWorker {
public:
    // What the worker tells the dispatcher: a render started; a queued
    // entry was answered (delivered, failed or skipped), with its measured
    // GL time in ms or -1.
    struct Hooks {
        std::function<void(const balancer::Dispatcher::Ticket&)> started;
        std::function<void(const balancer::Dispatcher::Ticket&, const balancer::RequestShape&,
                           double)>
            done;
        // With the frame cache, for a render others wait for (its key): its
        // frame, and whether it may be kept; or why it will not come (no
        // error: it was not rendered, the waiters are queued again).
        std::function<void(const std::string&, const FrameInfo&, const SharedJpeg&,
                           std::shared_ptr<const WarpSource>, bool)>
            shared;
        std::function<void(const std::string&, const std::optional<ProtocolError>&)> unshared;
        // Whether another connection waits for the render of a key.
        std::function<bool(const std::string&)> waited;
    };

    RenderWorker(int index, int device, const RenderServiceConfig& config,
                 std::shared_ptr<const RenderScene> scene, std::shared_ptr<const CellData> cell,
                 Metrics& metrics, Hooks hooks);
    ~RenderWorker();
    RenderWorker(const RenderWorker&) = delete;
    RenderWorker& operator=(const RenderWorker&) = delete;

    void push(std::shared_ptr<RenderMailbox> mailbox);
    // Queues a warp of a cached frame as a provisional answer to a render
    // waiting in its mailbox (reprojection), ahead of the renders.
    void warp(command::Warp warp);
    // Renders the cell with the layers of `mask` (bit i: layer i) visible,
    // from viewpoint `viewpoint` of `viewpoints` around the framing camera,
    // at width x height, and returns the time to pixels in memory in ms
    // (-1 when it failed or the worker stops). Blocks; not on this worker.
    double sample(std::uint64_t mask, int viewpoint, int viewpoints, int width, int height,
                  const std::vector<balancer::SettingValue>& settings = {});
    // Swaps to `cell` at the next frame boundary: a renderer of the current
    // scene is built for it and warmed up first; if that fails, the old
    // data serve on.
    void reload(std::shared_ptr<const CellData> cell);
    // Phase one of a render-scene reload, at the next frame boundary: builds
    // a renderer of `scene` (its own GL resources) beside the current one
    // and renders a warm-up frame with it. The future says whether it
    // built; the current renderer serves on either way.
    [[nodiscard]] std::future<ReloadResult> prepareScene(std::shared_ptr<const RenderScene> scene);
    // Phase two: the prepared renderer replaces the current one (commit) at
    // the next frame boundary, or is dropped.
    void finishScene(bool commit);
    // Recompiles every program from the shader files at the next frame
    // boundary; on a compile or link error the old programs keep serving and
    // status().shaderError says why (file and line) until a reload succeeds.
    void reloadShaders();
    // Finishes the frame in hand, answers the waiting ones with
    // shutting_down, and joins both threads.
    void stop();

    // The warps' GL time so far, a moving average in ms (0: none yet), and
    // how many wait in the warp lane (each goes before every render).
    [[nodiscard]] double warpMs() const noexcept { return mWarpMs.load(); }
    [[nodiscard]] std::size_t warpsQueued() const noexcept { return mWarpsQueued.load(); }
    [[nodiscard]] bool ready() const noexcept { return mReady.load(); }
    [[nodiscard]] bool failed() const noexcept { return mFailed.load(); }
    // Blocks until the worker's start-up ended, ready or failed.
    void waitUntilStarted() const noexcept { mStarted.wait(false); }
    // Everything but load, which the dispatcher knows.
    [[nodiscard]] WorkerStatus status() const;

private:
    struct GlState;
    struct Prepared;

    // The GL thread: starts up, then carries out commands until stopped.
    void glMain(const std::stop_token& stop);
    // The context, the renderer and its warm-up frame; null when the worker
    // could not start (it answers renders with an error then).
    [[nodiscard]] std::unique_ptr<GlState> startUp();
    // What a mailbox held when the worker took it (job empty when a
    // replacement raced it), and where the answer goes (null: client gone).
    using Taken = RenderMailbox::Taken;
    [[nodiscard]] static Taken take(RenderMailbox& mailbox);

    // One command each, on the GL thread; `gl` is null when the worker is out
    // of service, and a render that lost the context rebuilds it.
    void execute(std::unique_ptr<GlState>& gl, command::Render& render);
    void execute(std::unique_ptr<GlState>& gl, command::Sample& job);
    void execute(std::unique_ptr<GlState>& gl, command::Warp& warp);
    void execute(std::unique_ptr<GlState>& gl, command::SwapCell& swap);
    void execute(std::unique_ptr<GlState>& gl, command::ReloadShaders& reload);
    void execute(std::unique_ptr<GlState>& gl, command::PrepareScene& request);
    void execute(std::unique_ptr<GlState>& gl, command::FinishScene& finish);
    // The answer to a command still queued when the worker stops.
    void refuse(Command& command);

    // Renders and hands the frame to the encoder, or answers with an error;
    // false when the context was lost doing it (the worker must rebuild).
    [[nodiscard]] bool renderOne(GlState& gl, Taken taken);
    // A new context in place of a lost one, with the same render scene and
    // data uploaded again; after a few failed tries the worker is failed.
    void rebuild(std::unique_ptr<GlState>& gl);
    // Gives the ring what the encoder released and waits until a read-back
    // slot is free (all: until every slot is); GL thread only.
    void waitForFreeSlot(GlState& gl) { waitForSlots(gl, false); }
    void waitForSlots(GlState& gl, bool all);
    // A renderer of `scene` over `cell` with resources of its own, warmed up
    // by one small frame; throws what building or rendering threw.
    Prepared prepare(GlState& gl, std::shared_ptr<const RenderScene> scene,
                     std::shared_ptr<const CellData> cell);
    // The encoder is done with `job`: its slot goes back to the ring, its
    // JPEG to the client and the frame cache, or its error.
    void deliver(EncodeJob& job, const std::shared_ptr<FrameSink>& sink, EncodedFrame encoded);
    void fail(const std::shared_ptr<FrameSink>& sink, const ProtocolError& error);
    // `frame` as an H.264 `unit`, counted in the H.264 metrics.
    [[nodiscard]] FrameInfo videoFrame(const FrameInfo& frame, const VideoStream::Unit& unit);

    const int mIndex;
    const int mDevice;
    const RenderServiceConfig& mConfig;
    Metrics& mMetrics;
    Hooks mHooks;
    // What the GL thread starts with.
    const std::shared_ptr<const RenderScene> mScene;
    const std::shared_ptr<const CellData> mCell;

    // What status() reports, written by the GL thread.
    mutable std::mutex mStatusMutex;
    std::string mSceneError;
    std::uint64_t mSceneReloads = 0;
    std::string mShaderError;
    std::uint64_t mShaderReloads = 0;
    std::string mDeviceName;
    std::string mEglVendor;
    std::string mDriver;
    std::string mError;
    double mWarmupMs = 0.0;
    std::optional<Camera> mFraming;

    std::atomic<bool> mReady{false};
    std::atomic<bool> mFailed{false};
    std::atomic<bool> mStarted{false}; // start-up over (ready or failed); waited on
    std::atomic<std::uint64_t> mFrames{0};
    std::atomic<std::uint64_t> mErrors{0};
    std::atomic<std::uint64_t> mRebuilds{0};
    std::atomic<double> mWarpMs{0.0};
    // GL thread only: frames keep their depth until then (renderOne).
    static constexpr std::chrono::seconds BUSY_WINDOW{10};
    std::chrono::steady_clock::time_point mBusyUntil;
    std::atomic<std::size_t> mWarpsQueued{0};
    std::atomic<bool> mResetNotification{false};

    // The GL thread's inbox, then its encoder, then the thread itself: each
    // exists before the next starts and outlives it.
    CommandQueue mCommands;
    FrameEncoder mEncoder;
    std::jthread mGlThread;
};

} // namespace marion::server
