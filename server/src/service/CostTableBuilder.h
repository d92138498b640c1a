#pragma once
// The balancer's cost table as the service builds it (paper §5.4.2): read
// back when one persisted for this cell, scene version, plan and devices,
// else timed on the render workers, on a thread of its own: the visibility
// masks and sizes first (the server is ready then), the cost settings after,
// while it serves. A reload times it anew while the old table serves.

#include "RenderService.h"

#include <marion/balancer/CostSampling.h>

#include <atomic>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

namespace marion::server {

class CostTableBuilder {
public:
    // What a table is timed for, read as each build starts.
    struct Subject {
        std::shared_ptr<const CellData> cell;
        std::vector<balancer::CostSetting> settings;
        std::string sceneVersion;
    };

    // Samples on `workers` and installs each table in `dispatcher`; both
    // outlive the builder.
    CostTableBuilder(const RenderServiceConfig& config, std::vector<std::string> layers,
                     const std::vector<std::unique_ptr<RenderWorker>>& workers,
                     balancer::Dispatcher& dispatcher, std::function<Subject()> subject);
    // Stops (see stop()).
    ~CostTableBuilder();
    CostTableBuilder(const CostTableBuilder&) = delete;
    CostTableBuilder& operator=(const CostTableBuilder&) = delete;

    // With the cost policy, builds the first table once every worker has
    // started, reading a persisted one when it fits; with another policy
    // there is nothing to build and the costs are ready at once.
    void start();
    // Times the table anew (after a reload); while a build runs, it starts
    // over when it ends, as what it timed may be of the old data or code.
    void resample();
    // A table serves.
    [[nodiscard]] bool ready() const noexcept { return mReady.load(); }
    // Blocks until ready() (true) or stop() (false).
    [[nodiscard]] bool waitUntilReady() const;
    // Sampling ends at its next sample and no build starts again (drain).
    void cancel();
    // cancel(), wakes waitUntilReady() and joins the sampling thread.
    void stop();

    // GET /api/costs: the policy, the sampling report and the table, with
    // the service's current `sceneVersion`.
    [[nodiscard]] std::string toJson(const std::string& sceneVersion) const;

private:
    // Builds, and again while a resample was asked for meanwhile.
    void run(const std::stop_token& stop, bool readCache);
    // One table: read back when `readCache` and one fits, else sampled (and
    // persisted when no sample failed).
    void build(const std::stop_token& stop, bool readCache);
    void install(balancer::CostTable table);

    const RenderServiceConfig& mConfig;
    const std::vector<std::string> mLayers;
    const std::vector<std::unique_ptr<RenderWorker>>& mWorkers;
    balancer::Dispatcher& mDispatcher;
    const std::function<Subject()> mSubject;

    std::atomic<bool> mReady{false};
    std::atomic<int> mGeneration{0}; // tables built or read so far
    mutable std::mutex mMutex;       // guards what follows
    mutable std::condition_variable mReadyWake;
    bool mStopped = false;
    bool mCancelled = false;
    bool mRunning = false; // a build runs on mThread
    bool mPending = false; // asked to build again when it ends
    balancer::SamplingReport mSampling;
    bool mFromCache = false;
    bool mSettingsPending = false; // the masks' table serves until they are timed
    std::jthread mThread;
};

} // namespace marion::server
