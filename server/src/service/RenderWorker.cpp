#include "Metrics.h"
#include "RenderWorker.h"
#include "RenderWorkerGl.h"

#include <marion/codec/ImageCodec.h>
#include <marion/core/Error.h>
#include <marion/core/FaultInjection.h>
#include <marion/gl/RenderTarget.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <thread>
#include <utility>

namespace marion::server {

namespace {

// The context was lost during a render (GPU reset).
struct LostContext : std::runtime_error {
    using std::runtime_error::runtime_error;
};

} // namespace

RenderWorker::RenderWorker(int index, int device, const RenderServiceConfig& config,
                           std::shared_ptr<const RenderScene> scene,
                           std::shared_ptr<const CellData> cell, Metrics& metrics, Hooks hooks)
    : mIndex(index)
    , mDevice(device)
    , mConfig(config)
    , mMetrics(metrics)
    , mHooks(std::move(hooks))
    , mScene(std::move(scene))
    , mCell(std::move(cell))
    , mEncoder(
          config.encodeThreads, index,
          [this](EncodeJob& job, const std::shared_ptr<FrameSink>& sink, EncodedFrame encoded) {
              deliver(job, sink, std::move(encoded));
          },
          mHooks.waited)
    , mGlThread([this](const std::stop_token& stop) { glMain(stop); }) {}

RenderWorker::~RenderWorker() {
    stop();
}

void RenderWorker::push(std::shared_ptr<RenderMailbox> mailbox) {
    // Refused only after stop(), when the service takes no more renders.
    (void)mCommands.push(command::Render{std::move(mailbox)});
}

void RenderWorker::warp(command::Warp warp) {
    mWarpsQueued.fetch_add(1);
    if (!mCommands.push(std::move(warp))) {
        mWarpsQueued.fetch_sub(1);
    }
}

void RenderWorker::reload(std::shared_ptr<const CellData> cell) {
    (void)mCommands.push(command::SwapCell{std::move(cell)});
}

std::future<ReloadResult> RenderWorker::prepareScene(std::shared_ptr<const RenderScene> scene) {
    std::promise<ReloadResult> result;
    std::future<ReloadResult> answer = result.get_future();
    if (!mCommands.push(command::PrepareScene{std::move(scene), std::move(result)})) {
        std::promise<ReloadResult> refused;
        refused.set_value(ReloadResult::refused("the worker is stopping"));
        return refused.get_future();
    }
    return answer;
}

void RenderWorker::finishScene(bool commit) {
    (void)mCommands.push(command::FinishScene{commit});
}

void RenderWorker::reloadShaders() {
    (void)mCommands.push(command::ReloadShaders{});
}

double RenderWorker::sample(std::uint64_t mask, int viewpoint, int viewpoints, int width,
                            int height, const std::vector<balancer::SettingValue>& settings) {
    command::Sample job{mask, viewpoint, std::max(1, viewpoints), {width, height}, settings, {}};
    std::future<double> result = job.result.get_future();
    if (!mCommands.push(std::move(job))) {
        return -1.0; // stopping
    }
    return result.get();
}

void RenderWorker::stop() {
    if (mGlThread.joinable()) {
        mGlThread.request_stop();
        mGlThread.join(); // it finishes the encoder
    }
    mEncoder.finish(); // in case the GL thread never ran
}

WorkerStatus RenderWorker::status() const {
    WorkerStatus status;
    status.worker = mIndex;
    status.deviceIndex = mDevice;
    status.ready = mReady.load();
    status.frames = mFrames.load();
    status.errors = mErrors.load();
    status.rebuilds = mRebuilds.load();
    status.resetNotification = mResetNotification.load();
    status.encodeThreads = mConfig.encodeThreads;
    const std::lock_guard lock(mStatusMutex);
    status.device = mDeviceName;
    status.eglVendor = mEglVendor;
    status.driver = mDriver;
    status.error = mError;
    status.warmupMs = mWarmupMs;
    status.framing = mFraming;
    status.shaderError = mShaderError;
    status.shaderReloads = mShaderReloads;
    status.sceneError = mSceneError;
    status.sceneReloads = mSceneReloads;
    return status;
}

void RenderWorker::fail(const std::shared_ptr<FrameSink>& sink, const ProtocolError& error) {
    mErrors.fetch_add(1);
    mMetrics.countError(error.code);
    if (sink) {
        sink->sendText(errorJson(error));
    }
}

void RenderWorker::glMain(const std::stop_token& stop) {
    std::unique_ptr<GlState> gl = startUp();
    mStarted.store(true);
    mStarted.notify_all();
    while (std::optional<Command> command = mCommands.pop(stop)) {
        std::visit([&](auto& what) { execute(gl, what); }, *command);
    }
    // Whatever is still queued gets an answer.
    for (Command& command : mCommands.close()) {
        refuse(command);
    }
    // The encoder finishes the frames it holds, then the read-back ring and
    // every GL object go with the context, on this thread.
    mEncoder.finish();
}

std::unique_ptr<RenderWorker::GlState> RenderWorker::startUp() {
    try {
        const auto start = WorkerClock::now();
        auto gl = std::make_unique<GlState>(mDevice);
        {
            const std::lock_guard lock(mStatusMutex);
            mDeviceName = gl->context.device().renderer;
            mEglVendor = gl->context.device().eglVendor;
            mDriver = gl->context.device().driver;
        }
        // A first frame compiles every shader and uploads the data, so the
        // first client does not wait for that.
        gl->current = prepare(*gl, mScene, mCell);
        {
            const std::lock_guard lock(mStatusMutex);
            mWarmupMs = millisecondsSince(start);
            mFraming = gl->frameRenderer().framingCamera({1600, 900});
        }
        const DeviceInfo& device = gl->context.device();
        mResetNotification.store(gl->context.resetNotification());
        spdlog::info("worker {} on device {}: EGL vendor \"{}\", renderer \"{}\"{}{}; JPEG on {} "
                     "thread(s); ready after {:.0f} ms",
                     mIndex, mDevice, device.eglVendor, device.renderer,
                     device.software ? " (software rasteriser)" : "",
                     gl->context.resetNotification() ? "" : ", no GPU-reset notification",
                     mConfig.encodeThreads, millisecondsSince(start));
        mReady.store(true);
        return gl;
    } catch (const std::exception& error) {
        spdlog::error("worker {} on device {} could not start: {}", mIndex, mDevice, error.what());
        {
            const std::lock_guard lock(mStatusMutex);
            mError = std::string("could not start: ") + error.what();
        }
        mFailed.store(true);
        return nullptr;
    }
}

void RenderWorker::refuse(Command& command) {
    if (auto* render = std::get_if<command::Render>(&command)) {
        const Taken taken = take(*render->mailbox);
        if (taken.job) {
            const ProtocolError error{taken.job->message.id, ErrorCode::ShuttingDown,
                                      "the server is shutting down; the render was not started"};
            fail(taken.sink, error);
            if (!taken.job->cacheKey.empty()) {
                mHooks.unshared(taken.job->cacheKey, error);
            }
        }
        mHooks.done(taken.ticket, taken.shape, -1.0);
    } else if (auto* warp = std::get_if<command::Warp>(&command)) {
        mWarpsQueued.fetch_sub(1);
        mHooks.done(warp->ticket, {}, -1.0);
    } else if (auto* timing = std::get_if<command::Sample>(&command)) {
        timing->result.set_value(-1.0);
    } else if (auto* scene = std::get_if<command::PrepareScene>(&command)) {
        scene->result.set_value(ReloadResult::refused("the worker is stopping"));
    }
    // A swap or a shader reload still waiting is not made.
}

void RenderWorker::execute(std::unique_ptr<GlState>& gl, command::Render& render) {
    Taken taken = take(*render.mailbox);
    if (!taken.job || !taken.sink) {
        // Nobody to answer: the client has gone (whoever waited for the
        // same frame is queued again).
        if (taken.job && !taken.job->cacheKey.empty()) {
            mHooks.unshared(taken.job->cacheKey, std::nullopt);
        }
        mHooks.done(taken.ticket, taken.shape, -1.0);
        return;
    }
    if (!gl) {
        std::string why;
        {
            const std::lock_guard lock(mStatusMutex);
            why = mError;
        }
        const ProtocolError error{taken.job->message.id, ErrorCode::Internal,
                                  "worker " + std::to_string(mIndex) +
                                      " is out of service: " + why};
        fail(taken.sink, error);
        if (!taken.job->cacheKey.empty()) {
            mHooks.unshared(taken.job->cacheKey, error);
        }
        mHooks.done(taken.ticket, taken.shape, -1.0);
        return;
    }
    mHooks.started(taken.ticket);
    if (!renderOne(*gl, std::move(taken))) {
        rebuild(gl);
    }
}

void RenderWorker::execute(std::unique_ptr<GlState>& gl, command::Sample& job) {
    if (!gl) {
        job.result.set_value(-1.0);
        return;
    }
    try {
        ParameterSet parameters = gl->renderer().defaults();
        const auto& layers = gl->cell().layers;
        for (std::size_t i = 0; i < layers.size() && i < 63; ++i) {
            parameters.set(layers[i].name + ".visible", ((job.mask >> i) & 1u) != 0);
        }
        // A value the schema refuses fails the sample (ConfigError, below).
        for (const balancer::SettingValue& setting : job.settings) {
            parameters.set(setting.name, setting.value);
        }
        // Viewpoints evenly around the framing camera's target, about z.
        Camera camera = gl->frameRenderer().framingCamera(job.size);
        const float angle =
            6.2831853f * static_cast<float>(job.viewpoint) / static_cast<float>(job.viewpoints);
        const glm::vec3 offset = camera.eye - camera.target;
        const float c = std::cos(angle);
        const float s = std::sin(angle);
        camera.eye = camera.target +
                     glm::vec3(c * offset.x - s * offset.y, s * offset.x + c * offset.y, offset.z);
        const auto start = WorkerClock::now();
        const RenderTarget& frame =
            *gl->frameRenderer()
                 .render({job.size, camera, std::nullopt}, std::move(parameters))
                 .target;
        waitForFreeSlot(*gl); // as a frame would wait for one
        const PixelReadback::Ticket ticket = gl->readback.start(frame);
        (void)gl->readback.wait(ticket);
        const double ms = millisecondsSince(start);
        gl->readback.release(ticket);
        job.result.set_value(ms);
    } catch (const std::exception& error) {
        spdlog::warn("worker {}: cost sample failed: {}", mIndex, error.what());
        job.result.set_value(-1.0);
    }
}

void RenderWorker::execute(std::unique_ptr<GlState>& gl, command::Warp& warp) {
    // Its ticket closes whichever way the warp ends (nothing to learn).
    mWarpsQueued.fetch_sub(1);
    struct Done {
        const Hooks& hooks;
        const balancer::Dispatcher::Ticket& ticket;
        ~Done() { hooks.done(ticket, {}, -1.0); }
    } done{mHooks, warp.ticket};
    // Worth the work only while the render still waits: once a worker has
    // taken it, its exact frame is on the way.
    if (!gl || !gl->current.reprojector || !warp.mailbox->waiting(warp.frame.id)) {
        mMetrics.reprojectSkipped.fetch_add(1);
        return;
    }
    mHooks.started(warp.ticket);
    const auto start = WorkerClock::now();
    try {
        const WarpSource& source = *warp.source.frame.warp;
        const Image colour = decodeJpeg(*warp.source.frame.jpeg);
        const Extent size{warp.frame.width, warp.frame.height};
        const Reprojected warped = gl->current.reprojector->reproject(
            {colour.view(), source.depth, source.depthSize, source.camera}, warp.camera, size);
        if (warped.inventedFraction > mConfig.reprojection.maxInvented) {
            spdlog::debug("worker {}: warp for render {} refused: it invents {:.1f} % of the frame",
                          mIndex, warp.frame.id, warped.inventedFraction * 100.0);
            mMetrics.reprojectRefused.fetch_add(1);
            return;
        }
        // Encoded and sent here, not by the encoder thread: this thread has
        // not taken the render yet, so the provisional frame goes before the
        // exact one, which cannot be rendered until the render is taken.
        waitForFreeSlot(*gl);
        const PixelReadback::Ticket ticket = gl->readback.start(*warped.target);
        const ImageView pixels = gl->readback.wait(ticket);
        FrameInfo frame = std::move(warp.frame);
        frame.worker = mIndex;
        frame.device = gl->context.device().renderer;
        frame.queueMs = millisecondsSince(warp.received, start);
        const auto encodeStart = WorkerClock::now();
        frame.renderMs = millisecondsSince(start, encodeStart);
        std::vector<std::uint8_t> jpeg;
        try {
            gl->warpEncoder.encode(pixels, {.quality = warp.quality}, jpeg);
        } catch (...) {
            gl->readback.release(ticket);
            throw;
        }
        gl->readback.release(ticket);
        frame.encodeMs = millisecondsSince(encodeStart);
        frame.bytes = jpeg.size();
        mMetrics.reprojectSeconds.observe(frame.renderMs * 1e-3);
        const double average = mWarpMs.load();
        mWarpMs.store(average > 0.0 ? 0.8 * average + 0.2 * frame.renderMs : frame.renderMs);
        if (warp.mailbox->sendProvisional(
                frame.id, frameJson(frame),
                std::make_shared<const std::vector<std::uint8_t>>(std::move(jpeg)))) {
            mMetrics.reprojected.fetch_add(1);
            mMetrics.frameBytes.fetch_add(frame.bytes);
        } else {
            mMetrics.reprojectSkipped.fetch_add(1);
        }
    } catch (const std::exception& error) {
        // The exact frame still comes: a warp that fails costs only itself.
        spdlog::warn("worker {}: the warp for render {} failed: {}", mIndex, warp.frame.id,
                     error.what());
        mMetrics.reprojectRefused.fetch_add(1);
    }
}

RenderWorker::Taken RenderWorker::take(RenderMailbox& mailbox) {
    return mailbox.take();
}

bool RenderWorker::renderOne(GlState& gl, Taken taken) {
    const auto start = WorkerClock::now();
    RenderJob& job = *taken.job;
    const std::shared_ptr<FrameSink>& sink = taken.sink;
    const RenderMessage& message = job.message;
    FrameInfo frame;
    frame.id = message.id;
    frame.width = message.width;
    frame.height = message.height;
    frame.worker = mIndex;
    frame.device = gl.context.device().renderer;
    frame.queueMs = millisecondsSince(job.received, start);
    frame.preset = message.preset;
    mMetrics.queueSeconds.observe(frame.queueMs * 1e-3);
    int quality = message.quality.value_or(mConfig.defaultQuality);
    bool keep = false;
    if (!job.cacheKey.empty()) {
        frame.cache = FrameSource::Miss;
        // A swap asked for but not yet made renders the old state under the
        // new state's key: shared with those waiting, never kept.
        keep = !mCommands.swapWaiting();
    }
    const auto failed = [&](const ProtocolError& error) {
        fail(sink, error);
        if (!job.cacheKey.empty()) {
            mHooks.unshared(job.cacheKey, error);
        }
        mHooks.done(taken.ticket, taken.shape, -1.0);
    };
    try {
        if (faults::fire("render-throw", mIndex)) {
            throw std::runtime_error("injected fault render-throw");
        }
        if (faults::fire("render-stall", mIndex)) {
            std::this_thread::sleep_for(std::chrono::seconds(1));
        }
        ParameterSet parameters = gl.renderer().defaults();
        for (const auto& [name, value] : message.params) {
            parameters.set(name, value);
        }
        // Only a frame the cache keeps is a source for warps, and with
        // --reproject busy only while the worker is busy (a render had to
        // wait for it in the last BUSY_WINDOW): warps are made only then,
        // and an idle server pays nothing for the depth (up to a sixth of a
        // 1280x720 frame on llvmpipe, bench/README.md "Dragging peak").
        if (taken.ticket.ahead > 0) {
            mBusyUntil = start + BUSY_WINDOW;
        }
        const bool warpable =
            keep && gl.current.reprojector != nullptr &&
            (mConfig.reprojection.policy == ReprojectPolicy::Always || start < mBusyUntil);
        const Extent size{message.width, message.height};
        const RenderedFrame rendered = gl.frameRenderer().render(
            {size, message.camera, message.preset, warpable}, std::move(parameters));
        std::shared_ptr<WarpSource> warp;
        if (warpable && rendered.depth != nullptr) {
            warp = std::make_shared<WarpSource>();
            warp->camera =
                message.camera ? *message.camera : gl.frameRenderer().framingCamera(size);
            warp->depthSize = rendered.renderedSize;
            warp->depth = gl.current.reprojector->encodeDepth(*rendered.depth,
                                                              rendered.renderedSize, warp->camera);
        }
        if (!message.quality && rendered.jpegQuality) {
            quality = *rendered.jpegQuality;
        }
        if (faults::fire("context-lost", mIndex)) {
            gl.context.markLost();
        }
        if (gl.context.lost()) {
            throw LostContext("the GPU context was lost while rendering");
        }
        waitForFreeSlot(gl);
        const PixelReadback::Ticket ticket = gl.readback.start(*rendered.target);
        auto encode = std::make_unique<EncodeJob>();
        encode->pixels = gl.readback.wait(ticket);
        encode->ticket = ticket;
        frame.renderMs = millisecondsSince(start);
        mMetrics.renderSeconds.observe(frame.renderMs * 1e-3);
        if (mConfig.policy == balancer::Policy::Cost) {
            frame.estimateMs = taken.ticket.estimateMs;
        }
        encode->sink = sink;
        encode->dispatch = taken.ticket;
        encode->shape = taken.shape;
        encode->frame = std::move(frame);
        encode->quality = quality;
        encode->cacheKey = job.cacheKey;
        encode->keep = keep;
        encode->warp = std::move(warp);
        encode->deadlineMs = job.deadlineMs;
        if (sink && message.codec == FrameCodec::H264) {
            encode->video = sink->videoStream();
        } else if (sink) {
            encode->tourVideo = sink->tourVideoStream();
        }
        mEncoder.push(std::move(encode));
    } catch (const ConfigError& error) {
        failed({message.id, ErrorCode::OutOfRange, error.what()});
    } catch (const std::exception& error) {
        if (gl.context.lost()) {
            spdlog::error("worker {}: render {} lost the GPU context ({}); rebuilding the worker",
                          mIndex, message.id, error.what());
            failed({message.id, ErrorCode::Internal,
                    "worker " + std::to_string(mIndex) +
                        " lost its GPU context (a GPU reset) during this render and is being "
                        "rebuilt; send the render again"});
            return false;
        }
        spdlog::error("worker {}: render {} failed: {}", mIndex, message.id, error.what());
        failed({message.id, ErrorCode::Internal, std::string("render failed: ") + error.what()});
    }
    return true;
}

void RenderWorker::deliver(EncodeJob& job, const std::shared_ptr<FrameSink>& sink,
                           EncodedFrame encoded) {
    mCommands.release(job.ticket);
    // The ticket closes before the answer goes: the client's next render,
    // sent the moment this frame arrives, must not find it still ahead (an
    // idle server would look busy and warp it). The table learns GL time to
    // pixels in memory, what it sampled.
    mHooks.done(job.dispatch, job.shape, encoded.error ? -1.0 : job.frame.renderMs);
    const bool shared = !job.cacheKey.empty();
    if (encoded.error) {
        fail(sink, *encoded.error);
        if (shared) {
            mHooks.unshared(job.cacheKey, *encoded.error);
        }
        return;
    }
    if (!sink && !shared) {
        return;
    }
    mMetrics.encodeSeconds.observe(job.frame.encodeMs * 1e-3);
    mFrames.fetch_add(1);
    SharedJpeg jpeg;
    if (!encoded.jpeg.empty()) {
        job.frame.bytes = encoded.jpeg.size();
        jpeg = std::make_shared<const std::vector<std::uint8_t>>(std::move(encoded.jpeg));
    }
    // Into the cache first: once the frame is sent, its client may ask for
    // the same state again, which must then be a hit, not a join of a
    // render that is over.
    if (shared) {
        if (jpeg) {
            mHooks.shared(job.cacheKey, job.frame, jpeg, std::move(job.warp), job.keep);
        } else {
            // An H.264 frame nobody waited for is not kept; a connection
            // that joined since renders for itself.
            mHooks.unshared(job.cacheKey, std::nullopt);
        }
    }
    if (job.deadlineMs) {
        const double ms = job.frame.queueMs + job.frame.renderMs + job.frame.encodeMs;
        (ms <= *job.deadlineMs ? mMetrics.deadlineMet : mMetrics.deadlineMissed).fetch_add(1);
    }
    if (!sink) {
        return;
    }
    if (encoded.video) {
        FrameInfo frame = videoFrame(job.frame, *encoded.video);
        mMetrics.frameBytes.fetch_add(frame.bytes);
        // Under the stream's lock (encoded.order): units leave in the order
        // they were coded.
        sink->sendVideoFrame(frameJson(frame), std::make_shared<const std::vector<std::uint8_t>>(
                                                   std::move(encoded.video->bytes)));
    } else if (encoded.tourVideo) {
        mMetrics.frameBytes.fetch_add(jpeg->size());
        FrameInfo unit = videoFrame(job.frame, *encoded.tourVideo);
        unit.encodeMs = encoded.tourVideo->ms; // the JPEG's is the presenter's
        // Under the tour stream's lock (encoded.tourOrder), alike.
        sink->sendPresentedFrame(
            frameJson(job.frame), jpeg,
            {frameJson(unit),
             std::make_shared<const std::vector<std::uint8_t>>(std::move(encoded.tourVideo->bytes)),
             unit.keyframe});
    } else {
        mMetrics.frameBytes.fetch_add(jpeg->size());
        sink->sendFrame(frameJson(job.frame), jpeg);
    }
}

FrameInfo RenderWorker::videoFrame(const FrameInfo& frame, const VideoStream::Unit& unit) {
    FrameInfo video = frame;
    video.codec = FrameCodec::H264;
    video.keyframe = unit.keyframe;
    video.bytes = unit.bytes.size();
    mMetrics.h264Frames.fetch_add(1);
    mMetrics.h264Bytes.fetch_add(video.bytes);
    if (video.keyframe) {
        mMetrics.h264Keyframes.fetch_add(1);
    }
    mMetrics.h264EncodeSeconds.observe(unit.ms * 1e-3);
    return video;
}

void RenderWorker::waitForSlots(GlState& gl, bool all) {
    // A slot comes free when the encoder is done with it.
    for (bool wait = false;; wait = true) {
        for (const PixelReadback::Ticket ticket : mCommands.takeReleased(wait)) {
            gl.readback.release(ticket);
        }
        if (all ? gl.readback.idle() : gl.readback.hasFreeSlot()) {
            return;
        }
    }
}

} // namespace marion::server
