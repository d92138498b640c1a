#include "CostTableBuilder.h"
#include "Metrics.h"
#include "RenderService.h"
#include "RenderWorker.h"
#include "SceneVersion.h"
#include "SingleFlight.h"

#include <marion/core/Error.h>
#include <marion/scene/QualityPreset.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <functional>

namespace marion::server {

namespace {

// The workers' queues as a mailbox places renders on them.
class WorkerQueues final : public RenderQueues {
public:
    // A warp to queue ahead of the render when `warrants` says its ticket
    // calls for one (reprojection), on the worker of the render.
    using Warrants = std::function<bool(const balancer::Dispatcher::Ticket&)>;

    WorkerQueues(balancer::Dispatcher& dispatcher,
                 const std::vector<std::unique_ptr<RenderWorker>>& workers, std::size_t maxLoad,
                 std::optional<command::Warp> warp = std::nullopt, Warrants warrants = {})
        : mDispatcher(dispatcher)
        , mWorkers(workers)
        , mMaxLoad(maxLoad)
        , mWarp(std::move(warp))
        , mWarrants(std::move(warrants)) {}

    std::optional<balancer::Dispatcher::Ticket> push(std::shared_ptr<RenderMailbox> mailbox,
                                                     const balancer::RequestShape& shape) override {
        std::optional<balancer::Dispatcher::Ticket> ticket = mDispatcher.assign(shape, mMaxLoad);
        if (ticket) {
            // The warp first: an idle worker would take the render before it.
            warpFor(*ticket, mailbox);
            mWorkers[ticket->worker]->push(std::move(mailbox));
        }
        return ticket;
    }
    balancer::Dispatcher::Ticket replace(const balancer::Dispatcher::Ticket& ticket,
                                         const balancer::RequestShape& shape,
                                         const std::shared_ptr<RenderMailbox>& mailbox) override {
        const balancer::Dispatcher::Ticket replaced = mDispatcher.replace(ticket, shape);
        warpFor(replaced, mailbox); // its render is still queued
        return replaced;
    }
    [[nodiscard]] std::string whyFull() const override {
        return "every worker has " + std::to_string(mMaxLoad) + " renders queued; try again later";
    }

private:
    void warpFor(const balancer::Dispatcher::Ticket& ticket,
                 const std::shared_ptr<RenderMailbox>& mailbox) {
        if (mWarp && mWarrants(ticket)) {
            // Its time counts on the worker, before the renders it goes ahead
            // of: what it measured so far, else a third of this render (the
            // splat's share in bench/README.md, "Reprojection").
            RenderWorker& worker = *mWorkers[ticket.worker];
            const double warpMs = worker.warpMs();
            mWarp->mailbox = mailbox;
            mWarp->ticket =
                mDispatcher.hold(ticket.worker, warpMs > 0.0 ? warpMs : ticket.estimateMs / 3.0);
            worker.warp(std::move(*mWarp));
        }
        mWarp.reset();
    }

    balancer::Dispatcher& mDispatcher;
    const std::vector<std::unique_ptr<RenderWorker>>& mWorkers;
    std::size_t mMaxLoad;
    std::optional<command::Warp> mWarp;
    Warrants mWarrants;
};

} // namespace

const char* reprojectPolicyName(ReprojectPolicy policy) noexcept {
    switch (policy) {
    case ReprojectPolicy::Off:
        return "off";
    case ReprojectPolicy::Busy:
        return "busy";
    case ReprojectPolicy::Always:
        break;
    }
    return "always";
}

std::optional<ReprojectPolicy> parseReprojectPolicy(std::string_view name) noexcept {
    for (const ReprojectPolicy policy :
         {ReprojectPolicy::Off, ReprojectPolicy::Busy, ReprojectPolicy::Always}) {
        if (name == reprojectPolicyName(policy)) {
            return policy;
        }
    }
    return std::nullopt;
}

RenderService::RenderService(RenderServiceConfig config, ServiceScene scene,
                             std::shared_ptr<const CellData> cell, Metrics& metrics)
    : mConfig(std::move(config))
    , mMetrics(metrics)
    , mDispatcher(std::make_unique<balancer::Dispatcher>(
          mConfig.policy, std::max<std::size_t>(1, mConfig.devices.size()))) {
    for (const CellLayer& layer : cell->layers) {
        mLayers.push_back(layer.name);
    }
    if (mLayers.size() > balancer::CostTable::MAX_LAYERS) {
        mLayers.resize(balancer::CostTable::MAX_LAYERS);
    }
    deriveSchema(scene, *cell);
    mScene = scene;
    mCell = cell;
    mCellSize = std::max(1e-3f, cell->bounds().radius() * 2.0f);
    if (mConfig.frameCacheBytes > 0) {
        mFlight = std::make_unique<SingleFlight>(
            mConfig.frameCacheBytes, mConfig.defaultQuality, mMetrics,
            [this](const std::shared_ptr<RenderMailbox>& mailbox, RenderJob job,
                   std::uint64_t submission) {
                return enqueue(mailbox, std::move(job), submission);
            },
            mConfig.reprojects() ? mConfig.reprojection.duplicate : NearDuplicate{});
    }
    RenderWorker::Hooks hooks;
    hooks.started = [this](const balancer::Dispatcher::Ticket& ticket) {
        mDispatcher->started(ticket);
    };
    hooks.done = [this](const balancer::Dispatcher::Ticket& ticket,
                        const balancer::RequestShape& shape, double ms) {
        mDispatcher->completed(ticket, shape, ms);
    };
    hooks.shared = [this](const std::string& key, const FrameInfo& frame, const SharedJpeg& jpeg,
                          std::shared_ptr<const WarpSource> warp, bool keep) {
        if (mFlight) {
            mFlight->complete(key, frame, jpeg, std::move(warp), keep);
        }
    };
    hooks.unshared = [this](const std::string& key, const std::optional<ProtocolError>& error) {
        if (mFlight) {
            mFlight->abandon(key, error);
        }
    };
    hooks.waited = [this](const std::string& key) {
        return mFlight != nullptr && mFlight->waited(key);
    };
    for (std::size_t i = 0; i < mConfig.devices.size(); ++i) {
        mWorkers.push_back(std::make_unique<RenderWorker>(
            static_cast<int>(i), mConfig.devices[i], mConfig, scene.scene, cell, mMetrics, hooks));
    }
    mCosts = std::make_unique<CostTableBuilder>(mConfig, mLayers, mWorkers, *mDispatcher, [this] {
        const std::lock_guard lock(mMutex);
        mSceneVersion = hashScene(*mSchema, mScene.build, mConfig.shaders);
        return CostTableBuilder::Subject{mCell, mCostSettings, mSceneVersion};
    });
    mCosts->start();
    if (mConfig.shaderPoll.count() > 0) {
        const auto stamp = [folder = mConfig.shaders] {
            FileStamps stamps;
            stamps.add(folder);
            return stamps;
        };
        mShaderWatcher = std::make_unique<FileWatcher>(
            mConfig.shaderPoll, stamp,
            [this](const FileStamps&) {
                reloadShadersIfChanged();
                return true;
            },
            stamp());
    }
}

RenderService::~RenderService() {
    stop();
}

void RenderService::deriveSchema(const ServiceScene& scene, const CellData& cell) {
    std::shared_ptr<const ParameterSchema> schema = scene.scene->schema(cell);
    if (!schema) {
        throw Error("the render scene \"" + scene.name + "\" declared no parameter schema");
    }
    std::vector<balancer::CostSetting> settings;
    if (mConfig.sampleSettings) {
        settings = costSettingsOf(*schema, mLayers);
        if (const std::string why = balancer::checkCostSettings(settings, mLayers.size());
            !why.empty()) {
            spdlog::warn("the scene's frame-cost hints are not usable ({}); the balancer times "
                         "visibility and size only",
                         why);
            settings.clear();
        }
    }
    std::string version = hashScene(*schema, scene.build, mConfig.shaders);
    const std::lock_guard lock(mMutex);
    mSchema = std::move(schema);
    mCostSettings = std::move(settings);
    mSceneVersion = std::move(version);
}

std::shared_ptr<const ParameterSchema> RenderService::schema() const {
    const std::lock_guard lock(mMutex);
    return mSchema;
}

std::vector<balancer::CostSetting> RenderService::costSettings() const {
    const std::lock_guard lock(mMutex);
    return mCostSettings;
}

ReloadResult RenderService::reloadScene(ServiceScene scene) {
    const std::lock_guard one(mSceneMutex);
    if (draining()) {
        return ReloadResult::refused("the server is draining");
    }
    std::shared_ptr<const CellData> cell;
    {
        const std::lock_guard lock(mMutex);
        cell = mCell;
    }
    // The schema first: a scene that cannot declare one never reaches a worker.
    std::shared_ptr<const ParameterSchema> schema;
    try {
        schema = scene.scene->schema(*cell);
    } catch (const std::exception& error) {
        return ReloadResult::refused("its schema() failed: " + std::string(error.what()));
    }
    if (!schema) {
        return ReloadResult::refused("it declared no parameter schema");
    }
    std::vector<std::future<ReloadResult>> prepared;
    for (const auto& worker : mWorkers) {
        prepared.push_back(worker->prepareScene(scene.scene));
    }
    std::string why;
    for (std::size_t i = 0; i < prepared.size(); ++i) {
        const ReloadResult built = prepared[i].get();
        if (!built.ok() && why.empty()) {
            why = "worker " + std::to_string(i) + ": " + built.why();
        }
    }
    if (!why.empty()) {
        for (const auto& worker : mWorkers) {
            worker->finishScene(false);
        }
        return ReloadResult::refused(why);
    }
    try {
        deriveSchema(scene, *cell);
    } catch (const std::exception& error) {
        for (const auto& worker : mWorkers) {
            worker->finishScene(false);
        }
        return ReloadResult::refused("its schema() failed: " + std::string(error.what()));
    }
    {
        const std::lock_guard lock(mMutex);
        mScene = scene;
    }
    for (const auto& worker : mWorkers) {
        worker->finishScene(true);
    }
    invalidateCache();
    if (mConfig.policy == balancer::Policy::Cost && mCosts->ready()) {
        mCosts->resample(); // the samples queue behind the swap on each worker
    }
    return ReloadResult::done();
}

balancer::RequestShape RenderService::shapeOf(const RenderMessage& message) const {
    // The parameters as the worker will render them. Protocol checked them
    // against the clients' schema, which a reload may have replaced since:
    // what this schema lacks is left out, and a failure only costs the
    // estimate its settings.
    std::shared_ptr<const ParameterSchema> schema;
    std::shared_ptr<const CellData> cell;
    {
        const std::lock_guard lock(mMutex);
        schema = mSchema;
        cell = mCell;
    }
    ParameterSet parameters(schema);
    double scale = 1.0;
    try {
        for (const auto& [name, value] : message.params) {
            if (schema->find(name) != nullptr) {
                parameters.set(name, value);
            }
        }
        if (message.preset) {
            const QualitySettings settings = qualitySettings(*message.preset);
            applyQuality(settings, *cell, parameters);
            scale = static_cast<double>(settings.resolutionScale);
        }
    } catch (const std::exception&) {
        // The worker answers the render with the reason.
    }
    const auto number = [&](const std::string& name, double otherwise) {
        const ParameterSpec* spec = schema->find(name);
        return spec != nullptr && spec->type != ParameterType::Bool &&
                       spec->type != ParameterType::Colour
                   ? parameters.number(name)
                   : otherwise;
    };
    const auto flag = [&](const std::string& name) {
        const ParameterSpec* spec = schema->find(name);
        return spec == nullptr || spec->type != ParameterType::Bool || parameters.flag(name);
    };
    balancer::RequestShape shape;
    for (std::size_t i = 0; i < mLayers.size(); ++i) {
        if (flag(mLayers[i] + ".visible") && number(mLayers[i] + ".opacity", 1.0) > 0.0) {
            shape.mask |= std::uint64_t{1} << i;
        }
    }
    shape.pixels = static_cast<double>(message.width) * message.height * scale * scale;
    // In the order of the table's settings, which a reload replaces only
    // once the new table is timed.
    const std::shared_ptr<const balancer::CostTable> table = mDispatcher->table();
    if (table) {
        for (const balancer::CostSetting& setting : table->settings()) {
            shape.settings.push_back(number(setting.name, setting.baseline));
        }
    }
    return shape;
}

std::string RenderService::sceneVersion() const {
    const std::lock_guard lock(mMutex);
    return mSceneVersion;
}

SubmitResult RenderService::submit(const std::shared_ptr<RenderMailbox>& mailbox, RenderJob job) {
    mLastInteractive.store(std::chrono::steady_clock::now().time_since_epoch().count(),
                           std::memory_order_relaxed);
    return enqueue(mailbox, std::move(job), std::nullopt);
}

SubmitResult RenderService::submitBackground(const std::shared_ptr<RenderMailbox>& mailbox,
                                             RenderJob job) {
    return enqueue(mailbox, std::move(job), std::nullopt);
}

std::chrono::steady_clock::time_point RenderService::lastInteractive() const noexcept {
    return std::chrono::steady_clock::time_point(
        std::chrono::steady_clock::duration(mLastInteractive.load(std::memory_order_relaxed)));
}

std::size_t RenderService::idleWorkers() const {
    std::size_t idle = 0;
    for (std::size_t i = 0; i < mWorkers.size(); ++i) {
        if (!mWorkers[i]->failed() && mDispatcher->queued(i) == 0) {
            ++idle;
        }
    }
    return idle;
}

SubmitResult RenderService::enqueue(const std::shared_ptr<RenderMailbox>& mailbox, RenderJob job,
                                    std::optional<std::uint64_t> rejoining) {
    const std::uint64_t id = job.message.id;
    if (draining()) {
        return {false, std::nullopt,
                ProtocolError{id, ErrorCode::ShuttingDown,
                              "the server is shutting down and takes no more renders"}};
    }
    if (!ready()) {
        return {false, std::nullopt,
                ProtocolError{id, ErrorCode::NotReady,
                              notReadyReason() + "; try again when /readyz answers 200"}};
    }
    // Workers that failed to start take no work while another can.
    for (std::size_t i = 0; i < mWorkers.size(); ++i) {
        if (mWorkers[i]->failed() && mDispatcher->queued(i) == 0) {
            (void)mDispatcher->exclude(i);
        }
    }
    // Under a deadline, the best preset predicted to meet it; when none
    // does, the lowest, answered first by a warp if one can be made.
    const Deadline deadline = fitDeadline(job);
    if (deadline.degraded) {
        mMetrics.deadlineDegraded.fetch_add(1);
    }
    std::string key;
    if (mFlight) {
        std::shared_ptr<const ParameterSchema> schema;
        float cellSize = 1.0f;
        {
            const std::lock_guard lock(mMutex);
            schema = mSchema;
            cellSize = mCellSize;
        }
        key = mFlight->keyOf(job.message, schema, cellSize);
    }
    // A cached frame near enough to warp to the render's camera, if the
    // policy may call for one.
    std::optional<NearFrame> near;
    if (mConfig.reprojects() && !key.empty() && job.message.camera) {
        near = mFlight->nearest(key, *job.message.camera, mConfig.reprojection.maxDegrees,
                                mConfig.reprojection.maxDolly);
    }
    if (deadline.late && near) {
        // A warp waits for the warps queued before it (they go before every
        // render): past the deadline it is no answer either.
        const RenderWorker& worker = *mWorkers[deadline.forecast.worker];
        const double warpMs =
            worker.warpMs() > 0.0 ? worker.warpMs() : deadline.forecast.estimateMs / 3.0;
        if (static_cast<double>(worker.warpsQueued() + 1) * warpMs > *mConfig.deadlineMs) {
            near.reset();
        }
    }
    if (deadline.late && !near) {
        return {false, std::nullopt,
                ProtocolError{id, ErrorCode::Overloaded,
                              "no quality preset renders in time for the " +
                                  std::to_string(std::lround(*mConfig.deadlineMs)) +
                                  " ms deadline now, and no cached frame is near enough to "
                                  "warp; try again later"}};
    }
    std::optional<command::Warp> warp;
    if (near) {
        warp.emplace();
        warp->source = *near;
        warp->camera = *job.message.camera;
        warp->frame.id = id;
        warp->frame.width = job.message.width;
        warp->frame.height = job.message.height;
        warp->frame.cache = FrameSource::Reprojected;
        warp->frame.preset = job.message.preset;
        warp->frame.reprojectDegrees = near->offset.degrees;
        warp->frame.reprojectDolly = near->offset.dolly;
        warp->quality = job.message.quality.value_or(
            job.message.preset ? qualitySettings(*job.message.preset).jpegQuality
                               : mConfig.defaultQuality);
        warp->received = job.received;
    }
    WorkerQueues queues(*mDispatcher, mWorkers, mConfig.maxLoadPerWorker, std::move(warp),
                        [this, late = deadline.late](const balancer::Dispatcher::Ticket& ticket) {
                            return late || warrantsWarp(ticket);
                        });
    const RenderMailbox::Route route{queues, shapeOf(job.message), mFlight.get(), std::move(key)};
    SubmitResult result = mailbox->submit(std::move(job), route, rejoining);
    if (result.replaced) {
        // Answered "dropped" by whoever submitted this one, on every path.
        mMetrics.dropped.fetch_add(1);
    }
    return result;
}

bool RenderService::warrantsWarp(const balancer::Dispatcher::Ticket& ticket) const {
    switch (mConfig.reprojection.policy) {
    case ReprojectPolicy::Off:
        return false;
    case ReprojectPolicy::Always:
        return true;
    case ReprojectPolicy::Busy:
        break;
    }
    // Without a cost table the dispatcher knows only what is ahead.
    return mConfig.policy == balancer::Policy::Cost && mDispatcher->table()
               ? ticket.waitMs > mConfig.reprojection.waitMs
               : ticket.ahead > 0;
}

RenderService::Deadline RenderService::fitDeadline(RenderJob& job) const {
    Deadline deadline;
    if (!mConfig.deadlineMs || mConfig.policy != balancer::Policy::Cost || !mDispatcher->table()) {
        return deadline; // no deadline, or nothing to predict with yet
    }
    job.deadlineMs = mConfig.deadlineMs;
    // The render as asked, then each lower preset (High renders at full
    // size too: below no preset comes Medium).
    std::vector<std::optional<QualityPreset>> choices{job.message.preset};
    for (const QualityPreset lower : {QualityPreset::Medium, QualityPreset::Low}) {
        if (!job.message.preset || *job.message.preset > lower) {
            choices.emplace_back(lower);
        }
    }
    RenderMessage trial = job.message;
    for (const std::optional<QualityPreset>& choice : choices) {
        trial.preset = choice;
        const std::optional<balancer::Dispatcher::Ticket> forecast =
            mDispatcher->forecast(shapeOf(trial), mConfig.maxLoadPerWorker);
        if (forecast) {
            deadline.forecast = *forecast;
        }
        if (forecast && forecast->waitMs + forecast->estimateMs <= *mConfig.deadlineMs) {
            deadline.degraded = choice != job.message.preset;
            job.message.preset = choice;
            return deadline;
        }
    }
    deadline.degraded = choices.back() != job.message.preset;
    deadline.late = true;
    job.message.preset = choices.back();
    return deadline;
}

void RenderService::invalidateCache() {
    if (mFlight) {
        mFlight->invalidate();
    }
}

FrameCacheStats RenderService::cacheStats() const {
    return mFlight ? mFlight->stats() : FrameCacheStats{};
}

bool RenderService::ready() const {
    return notReadyReason().empty();
}

std::string RenderService::notReadyReason() const {
    bool any = false;
    for (const auto& worker : mWorkers) {
        if (!worker->ready() && !worker->failed()) {
            return "the render workers are starting";
        }
        any = any || worker->ready();
    }
    if (!any) {
        return "no render worker could start (see /api/status)";
    }
    if (!mCosts->ready()) {
        return "the balancer is timing the visibility permutations (the cost table)";
    }
    return {};
}

void RenderService::waitUntilStarted() const {
    for (const auto& worker : mWorkers) {
        worker->waitUntilStarted();
    }
}

bool RenderService::waitUntilReady() const {
    waitUntilStarted();
    if (failed()) {
        return false;
    }
    return mCosts->waitUntilReady();
}

bool RenderService::failed() const {
    return !mWorkers.empty() &&
           std::all_of(mWorkers.begin(), mWorkers.end(), [](const auto& w) { return w->failed(); });
}

bool RenderService::idle() const {
    for (std::size_t i = 0; i < mWorkers.size(); ++i) {
        if (mDispatcher->queued(i) != 0) {
            return false;
        }
    }
    return true;
}

void RenderService::drain() {
    {
        const std::lock_guard lock(mMutex);
        mDraining = true;
    }
    mCosts->cancel();
}

bool RenderService::draining() const {
    const std::lock_guard lock(mMutex);
    return mDraining;
}

void RenderService::stop() {
    {
        const std::lock_guard lock(mMutex);
        mDraining = true;
        if (mStopped) {
            return;
        }
        mStopped = true;
    }
    // The shader watcher first (it may ask for a re-sample); sampling ends at
    // its next sample, and waitUntilReady() returns.
    mShaderWatcher.reset();
    mCosts->stop();
    for (const auto& worker : mWorkers) {
        worker->stop();
    }
}

void RenderService::reload(std::shared_ptr<const CellData> cell) {
    ServiceScene scene;
    {
        const std::lock_guard lock(mMutex);
        if (mStopped) {
            return;
        }
        mCell = cell;
        mCellSize = std::max(1e-3f, cell->bounds().radius() * 2.0f);
        scene = mScene;
    }
    try {
        deriveSchema(scene, *cell);
    } catch (const std::exception& error) {
        spdlog::error("the render scene has no schema for the reloaded cell: {}", error.what());
    }
    for (const auto& worker : mWorkers) {
        worker->reload(cell);
    }
    invalidateCache();
    if (mConfig.policy != balancer::Policy::Cost) {
        return;
    }
    // The old table keeps serving while the new data are timed in the
    // background (the workers take the samples between frames). A reload
    // with other layers keeps the old table: the masks would not match.
    std::vector<std::string> layers;
    for (const CellLayer& layer : cell->layers) {
        layers.push_back(layer.name);
    }
    if (layers != mLayers) {
        spdlog::warn("the reloaded cell has other layers; the cost table is kept as it was");
        return;
    }
    mCosts->resample();
}

void RenderService::reloadShadersIfChanged() {
    std::shared_ptr<const ParameterSchema> schema;
    std::string build;
    {
        const std::lock_guard state(mMutex);
        schema = mSchema;
        build = mScene.build;
    }
    const std::string scene = hashScene(*schema, build, mConfig.shaders);
    {
        const std::lock_guard state(mMutex);
        if (scene == mSceneVersion || build != mScene.build) {
            return; // touched, not changed; or a scene swap under way hashes it itself
        }
        mSceneVersion = scene;
    }
    spdlog::info("the shader files changed (scene version {}); reloading the programs", scene);
    for (const auto& worker : mWorkers) {
        worker->reloadShaders();
    }
    invalidateCache();
    if (mConfig.policy == balancer::Policy::Cost && mCosts->ready()) {
        mCosts->resample(); // the samples queue behind the reload on each worker
    }
}

std::vector<WorkerStatus> RenderService::status() const {
    std::vector<WorkerStatus> result;
    for (std::size_t i = 0; i < mWorkers.size(); ++i) {
        WorkerStatus status = mWorkers[i]->status();
        status.load = mDispatcher->queued(i);
        result.push_back(std::move(status));
    }
    return result;
}

std::string RenderService::costsJson() const {
    return mCosts->toJson(sceneVersion());
}

} // namespace marion::server
