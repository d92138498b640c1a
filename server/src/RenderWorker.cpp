#include "Metrics.h"
#include "RenderWorker.h"

#include <marion/core/Error.h>
#include <marion/core/FaultInjection.h>
#include <marion/gl/Context.h>
#include <marion/gl/RenderTarget.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scene/FrameRenderer.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>
#include <thread>
#include <utility>

namespace marion::server {

namespace {

using WorkerClock = std::chrono::steady_clock;

[[nodiscard]] double millisecondsSince(WorkerClock::time_point start,
                                       WorkerClock::time_point end = WorkerClock::now()) {
    return std::chrono::duration<double, std::milli>(end - start).count();
}

// Rebuilding a worker whose context was lost: tries before it is failed.
constexpr int REBUILD_ATTEMPTS = 3;

// The context was lost during a render (GPU reset).
struct LostContext : std::runtime_error {
    using std::runtime_error::runtime_error;
};

} // namespace

// A renderer built and warmed up: the scene code it came from, the data it
// renders, its own resources and the frame renderer over it. Members are
// declared (so destroyed) after what they use, and replaced in the
// reverse order for the same reason.
struct RenderWorker::Prepared {
    std::shared_ptr<const RenderScene> scene;
    std::shared_ptr<const CellData> cell;
    std::unique_ptr<ResourceManager> resources;
    std::unique_ptr<SceneRenderer> renderer;
    std::unique_ptr<FrameRenderer> frameRenderer; // presets, scaling, framing cameras

    Prepared() = default;
    Prepared(Prepared&&) noexcept = default;
    Prepared& operator=(Prepared&& other) noexcept {
        frameRenderer = std::move(other.frameRenderer);
        renderer = std::move(other.renderer);
        resources = std::move(other.resources);
        cell = std::move(other.cell);
        scene = std::move(other.scene);
        return *this;
    }
    Prepared(const Prepared&) = delete;
    Prepared& operator=(const Prepared&) = delete;
    ~Prepared() = default;
};

// Everything that lives in the worker's context, destroyed on its thread in
// reverse order of creation.
struct RenderWorker::GlState {
    // Read-back ring: one slot being encoded, one being filled, one spare.
    static constexpr std::size_t READBACK_SLOTS = 3;

    Context context;
    Prepared current;             // the renderer serving
    std::optional<Prepared> next; // a render-scene swap's, until decided
    PixelReadback readback{READBACK_SLOTS};

    explicit GlState(int device)
        : context(ContextOptions{.device = device, .debug = {}}) {}

    [[nodiscard]] SceneRenderer& renderer() const { return *current.renderer; }
    [[nodiscard]] FrameRenderer& frameRenderer() const { return *current.frameRenderer; }
    [[nodiscard]] const CellData& cell() const { return *current.cell; }
};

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
    , mEncoder(config.encodeThreads, index,
               [this](EncodeJob& job, const std::shared_ptr<FrameSink>& sink,
                      std::vector<std::uint8_t> jpeg, std::optional<ProtocolError> error) {
                   deliver(job, sink, std::move(jpeg), std::move(error));
               })
    , mGlThread([this](const std::stop_token& stop) { glMain(stop); }) {}

RenderWorker::~RenderWorker() {
    stop();
}

void RenderWorker::push(std::shared_ptr<RenderMailbox> mailbox) {
    // Refused only after stop(), when the service takes no more renders.
    (void)mCommands.push(command::Render{std::move(mailbox)});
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
        ParameterSet parameters = gl.renderer().defaults();
        for (const auto& [name, value] : message.params) {
            parameters.set(name, value);
        }
        const RenderedFrame rendered = gl.frameRenderer().render(
            {{message.width, message.height}, message.camera, message.preset},
            std::move(parameters));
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
                           std::vector<std::uint8_t> jpeg, std::optional<ProtocolError> error) {
    mCommands.release(job.ticket);
    const bool shared = !job.cacheKey.empty();
    if (error) {
        fail(sink, *error);
        if (shared) {
            mHooks.unshared(job.cacheKey, *error);
        }
    } else if (sink || shared) {
        mMetrics.encodeSeconds.observe(job.frame.encodeMs * 1e-3);
        job.frame.bytes = jpeg.size();
        mFrames.fetch_add(1);
        const SharedJpeg bytes = std::make_shared<const std::vector<std::uint8_t>>(std::move(jpeg));
        // Into the cache first: once the frame is sent, its client may ask
        // for the same state again, which must then be a hit, not a join of
        // a render that is over.
        if (shared) {
            mHooks.shared(job.cacheKey, job.frame, bytes, job.keep);
        }
        if (sink) {
            mMetrics.frameBytes.fetch_add(bytes->size());
            sink->sendFrame(frameJson(job.frame), bytes);
        }
    }
    // The table learns GL time to pixels in memory, what it sampled.
    mHooks.done(job.dispatch, job.shape, error ? -1.0 : job.frame.renderMs);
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

void RenderWorker::execute(std::unique_ptr<GlState>& gl, command::PrepareScene& request) {
    // Phase one of a render-scene reload: the new renderer is built and
    // warmed up beside the one serving.
    std::string error;
    if (gl) {
        try {
            const auto start = WorkerClock::now();
            gl->next = prepare(*gl, request.scene, gl->current.cell);
            spdlog::info("worker {}: new render scene built in {:.0f} ms", mIndex,
                         millisecondsSince(start));
        } catch (const std::exception& failure) {
            error = failure.what();
            gl->next.reset();
            spdlog::error("worker {}: the new render scene does not build, the old one serves "
                          "on: {}",
                          mIndex, error);
        }
    }
    {
        const std::lock_guard lock(mStatusMutex);
        mSceneError = error;
    }
    request.result.set_value(error.empty() ? ReloadResult::done() : ReloadResult::refused(error));
}

void RenderWorker::execute(std::unique_ptr<GlState>& gl, command::FinishScene& finish) {
    if (!gl || !gl->next) {
        return;
    }
    // Phase two, between two frames: the frames before were rendered by the
    // old code, the next by the new; the old renderer and its resources go
    // now.
    if (finish.commit) {
        gl->current = std::move(*gl->next);
        const std::lock_guard lock(mStatusMutex);
        ++mSceneReloads;
    }
    gl->next.reset();
}

void RenderWorker::execute(std::unique_ptr<GlState>& gl, command::SwapCell& swap) {
    if (!gl) {
        return;
    }
    try {
        gl->current = prepare(*gl, gl->current.scene, swap.cell);
        spdlog::info("worker {}: now rendering \"{}\" version {}", mIndex, swap.cell->name,
                     swap.cell->version);
    } catch (const std::exception& error) {
        spdlog::error("worker {}: could not load the reloaded cell, the old data serve on: {}",
                      mIndex, error.what());
    }
    if (gl->next) {
        // A render scene prepared for the old data waits for its decision:
        // it is rebuilt for the new data, so the swap does not bring the old
        // data back.
        try {
            gl->next = prepare(*gl, gl->next->scene, gl->current.cell);
        } catch (const std::exception& error) {
            spdlog::error("worker {}: the new render scene does not build for the reloaded "
                          "cell; the current one serves on: {}",
                          mIndex, error.what());
            gl->next.reset();
        }
    }
}

void RenderWorker::execute(std::unique_ptr<GlState>& gl, command::ReloadShaders& /*reload*/) {
    if (!gl) {
        return;
    }
    // Between frames: the frame before used the old programs, the next uses
    // the new ones, or the old ones if these do not build.
    std::string error;
    try {
        const auto start = WorkerClock::now();
        const std::size_t count = gl->current.resources->reloadPrograms();
        spdlog::info("worker {}: {} shader programs reloaded in {:.0f} ms", mIndex, count,
                     millisecondsSince(start));
    } catch (const std::exception& failure) {
        error = failure.what();
        spdlog::error("worker {}: shader reload failed, the previous programs serve on: {}", mIndex,
                      error);
    }
    const std::lock_guard lock(mStatusMutex);
    mShaderError = error;
    mShaderReloads += error.empty() ? 1u : 0u;
}

void RenderWorker::rebuild(std::unique_ptr<GlState>& gl) {
    const auto start = WorkerClock::now();
    const std::shared_ptr<const RenderScene> scene = gl->current.scene;
    const std::shared_ptr<const CellData> cell = gl->current.cell;
    // A render scene prepared and waiting for its commit is prepared again.
    const std::shared_ptr<const RenderScene> next = gl->next ? gl->next->scene : nullptr;
    // The encoder may still be reading frames read back before the loss
    // (they are in host memory): its slots come back first.
    waitForSlots(*gl, true);
    gl.reset(); // on a lost context, deleting its objects does nothing
    for (int attempt = 1;; ++attempt) {
        try {
            gl = std::make_unique<GlState>(mDevice);
            gl->current = prepare(*gl, scene, cell);
            if (next) {
                try {
                    gl->next = prepare(*gl, next, cell);
                } catch (const std::exception& error) {
                    spdlog::error("worker {}: the prepared render scene does not build on the "
                                  "new context: {}",
                                  mIndex, error.what());
                }
            }
            mResetNotification.store(gl->context.resetNotification());
            mRebuilds.fetch_add(1);
            spdlog::warn("worker {}: rebuilt after losing its context, in {:.0f} ms (a new "
                         "context, the data uploaded again)",
                         mIndex, millisecondsSince(start));
            return;
        } catch (const std::exception& error) {
            gl.reset();
            if (attempt == REBUILD_ATTEMPTS) {
                spdlog::error("worker {}: could not be rebuilt after losing its context ({} "
                              "tries): {}; it takes no more renders",
                              mIndex, attempt, error.what());
                {
                    const std::lock_guard lock(mStatusMutex);
                    mError =
                        std::string("lost its context and could not be rebuilt: ") + error.what();
                }
                mReady.store(false);
                mFailed.store(true);
                return;
            }
            spdlog::error("worker {}: rebuild try {} failed: {}; trying again", mIndex, attempt,
                          error.what());
            std::this_thread::sleep_for(std::chrono::seconds(attempt));
        }
    }
}

RenderWorker::Prepared RenderWorker::prepare(GlState& gl, std::shared_ptr<const RenderScene> scene,
                                             std::shared_ptr<const CellData> cell) {
    Prepared prepared;
    prepared.scene = std::move(scene);
    prepared.cell = std::move(cell);
    prepared.resources = std::make_unique<ResourceManager>(ShaderLibrary(mConfig.shaders));
    prepared.renderer = prepared.scene->createRenderer(*prepared.resources, prepared.cell);
    prepared.frameRenderer = std::make_unique<FrameRenderer>(*prepared.renderer, *prepared.cell);
    // One small 16:9 frame compiles the programs and uploads the data, so
    // neither the first client nor the first cost sample pays for it.
    const RenderedFrame frame = prepared.frameRenderer->render(
        {{64, 36}, std::nullopt, std::nullopt}, prepared.renderer->defaults());
    waitForFreeSlot(gl); // the encoder may still hold every slot
    const PixelReadback::Ticket ticket = gl.readback.start(*frame.target);
    (void)gl.readback.wait(ticket);
    gl.readback.release(ticket);
    return prepared;
}

} // namespace marion::server
