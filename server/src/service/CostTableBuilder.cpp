#include "CostTableBuilder.h"
#include "CostTableStore.h"
#include "RenderWorker.h"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

namespace marion::server {

CostTableBuilder::CostTableBuilder(const RenderServiceConfig& config,
                                   std::vector<std::string> layers,
                                   const std::vector<std::unique_ptr<RenderWorker>>& workers,
                                   balancer::Dispatcher& dispatcher,
                                   std::function<Subject()> subject)
    : mConfig(config)
    , mLayers(std::move(layers))
    , mWorkers(workers)
    , mDispatcher(dispatcher)
    , mSubject(std::move(subject)) {}

CostTableBuilder::~CostTableBuilder() {
    stop();
}

void CostTableBuilder::start() {
    if (mConfig.policy != balancer::Policy::Cost) {
        {
            const std::lock_guard lock(mMutex);
            mReady.store(true);
        }
        mReadyWake.notify_all();
        return;
    }
    const std::lock_guard lock(mMutex);
    mRunning = true;
    mThread = std::jthread([this](const std::stop_token& stop) { run(stop, true); });
}

void CostTableBuilder::resample() {
    const std::lock_guard lock(mMutex);
    if (mCancelled) {
        return;
    }
    if (mRunning) {
        mPending = true;
        return;
    }
    // The last build's thread has ended (or is about to): assigning joins it.
    mRunning = true;
    mThread = std::jthread([this](const std::stop_token& stop) { run(stop, false); });
}

bool CostTableBuilder::waitUntilReady() const {
    std::unique_lock lock(mMutex);
    mReadyWake.wait(lock, [this] { return mReady.load() || mStopped; });
    return mReady.load();
}

void CostTableBuilder::cancel() {
    const std::lock_guard lock(mMutex);
    mCancelled = true;
    mThread.request_stop();
}

void CostTableBuilder::stop() {
    std::jthread thread;
    {
        const std::lock_guard lock(mMutex);
        mCancelled = true;
        mStopped = true;
        mThread.request_stop();
        thread = std::move(mThread);
    }
    mReadyWake.notify_all();
    // `thread` joins here, outside the lock its build takes.
}

void CostTableBuilder::run(const std::stop_token& stop, bool readCache) {
    for (;;) {
        build(stop, readCache);
        readCache = false;
        const std::lock_guard lock(mMutex);
        if (!mPending || stop.stop_requested()) {
            mRunning = false;
            return;
        }
        mPending = false;
    }
}

void CostTableBuilder::build(const std::stop_token& stop, bool readCache) {
    for (const auto& worker : mWorkers) {
        worker->waitUntilStarted();
    }
    const Subject subject = mSubject();
    balancer::SamplingPlan plan;
    plan.layers = mLayers;
    plan.workers = mWorkers.size();
    plan.viewpoints = mConfig.sampleViewpoints;
    plan.repetitions = mConfig.sampleRepetitions;
    plan.width = mConfig.sampleWidth;
    plan.height = mConfig.sampleHeight;
    plan.secondWidth = 2 * mConfig.sampleWidth;
    plan.secondHeight = 2 * mConfig.sampleHeight;
    plan.thirdWidth = 4 * mConfig.sampleWidth;
    plan.thirdHeight = 4 * mConfig.sampleHeight;
    plan.settings = subject.settings;
    std::vector<std::string> devices;
    for (const auto& worker : mWorkers) {
        devices.push_back(worker->status().device);
    }
    const CostTableStore store(mConfig.costCache, *subject.cell, subject.sceneVersion, plan,
                               devices);
    const balancer::Sampler sampler = [this, &plan, &stop](const balancer::SampleRequest& request) {
        if (stop.stop_requested()) {
            return -1.0;
        }
        return mWorkers[request.worker]->sample(request.mask, request.viewpoint, plan.viewpoints,
                                                request.width, request.height, request.settings);
    };
    // First the masks and sizes (the server is ready once they are timed),
    // read back when a table persisted; then the settings.
    std::optional<balancer::CostTable> table;
    if (readCache) {
        table = store.read(mLayers);
    }
    balancer::SamplingReport report;
    if (table) {
        const bool complete = table->settings().size() == plan.settings.size();
        {
            const std::lock_guard lock(mMutex);
            mSampling = {};
            mFromCache = true;
            mSettingsPending = !complete;
        }
        if (complete) {
            install(std::move(*table));
            return;
        }
    } else {
        std::size_t settingValues = 0;
        for (const balancer::CostSetting& setting : plan.settings) {
            settingValues += setting.samples.size();
        }
        spdlog::info("sampling the cost table: {} visibility masks and {} values of {} cost "
                     "settings, x {} views x {} repetitions on {} worker(s)",
                     balancer::sampledMasks(mLayers.size()).size(), settingValues,
                     plan.settings.size(), plan.viewpoints, plan.repetitions, plan.workers);
        balancer::SamplingPlan masks = plan;
        masks.settings.clear();
        table = balancer::sampleCosts(masks, sampler, &report);
        spdlog::info("cost table of {} masks sampled in {:.1f} s: {} renders, {} failed, {} model",
                     balancer::sampledMasks(mLayers.size()).size(), report.seconds, report.renders,
                     report.failed,
                     report.model == balancer::CostModel::Full ? "full" : "additive");
        {
            const std::lock_guard lock(mMutex);
            mSampling = report;
            mFromCache = false;
            mSettingsPending = !plan.settings.empty();
        }
        // Saved at once: a restart before the settings are timed (they take
        // longer than the masks) reads the masks back and times only those.
        if (report.failed == 0 && !plan.settings.empty() && !stop.stop_requested()) {
            store.save(*table);
        }
    }
    if (!plan.settings.empty()) {
        // Then the settings, in the background of serving (the workers take
        // the samples between frames); the table of masks serves meanwhile,
        // and the finished table replaces it. After a reload the old table
        // serves until the new one is finished.
        if (!ready()) {
            install(*table);
        }
        balancer::CostTable full = table->withSettings(plan.settings);
        balancer::SamplingReport settings;
        balancer::sampleSettingCosts(full, plan, sampler, &settings);
        if (stop.stop_requested()) {
            return;
        }
        spdlog::info("cost settings sampled in {:.1f} s: {} renders, {} failed", settings.seconds,
                     settings.renders, settings.failed);
        {
            const std::lock_guard lock(mMutex);
            mSampling.seconds += settings.seconds;
            mSampling.renders += settings.renders;
            mSampling.failed += settings.failed;
            mSampling.settingSeconds = settings.seconds;
            mSampling.settingRenders = settings.renders;
            mSettingsPending = false;
        }
        report.failed += settings.failed;
        table = std::move(full);
    }
    if (report.failed == 0) {
        store.save(*table);
    }
    install(std::move(*table));
}

void CostTableBuilder::install(balancer::CostTable table) {
    mDispatcher.setTable(std::make_shared<balancer::CostTable>(std::move(table)));
    mGeneration.fetch_add(1);
    {
        const std::lock_guard lock(mMutex);
        mReady.store(true);
    }
    mReadyWake.notify_all();
}

std::string CostTableBuilder::toJson(const std::string& sceneVersion) const {
    using nlohmann::json;
    json out = {{"policy", balancer::policyName(mConfig.policy)},
                {"ready", mReady.load()},
                {"generation", mGeneration.load()}};
    const std::shared_ptr<const balancer::CostTable> table =
        mDispatcher.tableSnapshot(); // refined as renders complete
    const json parsed = table ? json::parse(table->toJson()) : json();
    if (table) {
        out["model"] = parsed["model"];
        out["reference_pixels"] = parsed["reference_pixels"];
        out["layers"] = parsed["layers"];
        out["settings"] = parsed["settings"];
        out["scene_version"] = sceneVersion;
        const std::lock_guard lock(mMutex);
        out["sampling"] = {{"seconds", mSampling.seconds},
                           {"setting_seconds", mSampling.settingSeconds},
                           {"renders", mSampling.renders},
                           {"setting_renders", mSampling.settingRenders},
                           {"failed", mSampling.failed},
                           {"from_cache", mFromCache},
                           // The settings are timed after the masks, while the server serves.
                           {"settings_pending", mSettingsPending}};
    }
    json workers = json::array();
    for (std::size_t i = 0; i < mWorkers.size(); ++i) {
        const WorkerStatus status = mWorkers[i]->status();
        json worker = {{"id", i},
                       {"device", status.device},
                       {"queued", mDispatcher.queued(i)},
                       {"load", mDispatcher.load(i)}};
        if (table) {
            worker["resolution_exponent"] = parsed["workers"][i]["resolution_exponent"];
            worker["entries"] = parsed["workers"][i]["entries"];
            // The additive model's terms (no entries then).
            worker["base_ms"] = parsed["workers"][i]["base_ms"];
            worker["layer_ms"] = parsed["workers"][i]["layer_ms"];
            // What each setting adds at each of its samples (settings[]).
            worker["setting_ms"] = parsed["workers"][i]["setting_ms"];
            worker["setting_exponent"] = parsed["workers"][i]["setting_exponent"];
        }
        workers.push_back(std::move(worker));
    }
    out["workers"] = std::move(workers);
    return out.dump();
}

} // namespace marion::server
