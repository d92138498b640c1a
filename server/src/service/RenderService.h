#pragma once
// The render workers and the queues in front of them (paper §5.4.2): one
// worker thread per EGL context, spread round-robin over the devices, each
// with its own GPU copy of the shared, read-only CellData. A request is
// queued on the worker the dispatcher picks, through its connection's
// RenderMailbox (at most one render waiting); with the frame cache, renders
// of one state are shared (SingleFlight). CostTableBuilder times the table
// the dispatcher estimates with.

#include "FrameCache.h"
#include "Protocol.h"
#include "ReloadResult.h"
#include "RenderMailbox.h"

#include <marion/balancer/CostSampling.h>
#include <marion/balancer/Dispatcher.h>
#include <marion/core/FileWatcher.h>
#include <marion/data/CellData.h>
#include <marion/scene/Scene.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace marion::server {

class CostTableBuilder;
class Metrics;
class RenderWorker;
class SingleFlight;

// When a render may first be answered by a cached frame of a nearby camera,
// warped to its own (paper §7): never; when the balancer's estimate says the
// render would wait longer than ReprojectionConfig::waitMs (or, without a
// cost table, behind another); or whenever such a frame is cached. The
// exact frame follows unless a newer render replaces it.
enum class ReprojectPolicy : std::uint8_t { Off, Busy, Always };
// "off", "busy", "always"; parseReprojectPolicy returns empty otherwise.
[[nodiscard]] const char* reprojectPolicyName(ReprojectPolicy policy) noexcept;
[[nodiscard]] std::optional<ReprojectPolicy> parseReprojectPolicy(std::string_view name) noexcept;

// The defaults come from bench/reprojection's study (bench/README.md,
// "Reprojection"): within 2 degrees and a tenth of the distance the splat
// keeps 23 to 29 dB against the exact frame and invents under 2.5 % of it.
struct ReprojectionConfig {
    ReprojectPolicy policy = ReprojectPolicy::Busy;
    double waitMs = 50.0;                // busy: the wait before a render that warrants a warp
    double maxDegrees = 2.0;             // CameraOffset::degrees a source frame may be away
    double maxDolly = 0.1;               // and CameraOffset::dolly
    double maxInvented = 0.05;           // share of the frame filled from geometry: more is refused
    NearDuplicate duplicate{0.25, 0.01}; // frames this near a kept one are not kept
};

struct RenderServiceConfig {
    std::vector<int> devices;      // EGL device index per worker
    std::filesystem::path shaders; // GLSL root
    int defaultQuality = 85;       // JPEG quality when a request names none
    int encodeThreads = 1;         // threads encoding one frame, per worker (JpegEncoder)
    std::size_t maxLoadPerWorker = 64;
    balancer::Policy policy = balancer::Policy::Cost;
    // Start-up sampling of the cost table (cost policy only).
    int sampleViewpoints = 2;
    int sampleRepetitions = 2;
    // The reference size of the table; the all-visible mask is timed at
    // twice it too, for the resolution law.
    int sampleWidth = 160;
    int sampleHeight = 90;
    // Time the settings the scene's schema says change frame time (effects,
    // blur radii, steps) as well as the masks; off: estimates know masks
    // and sizes only, and sampling is quicker.
    bool sampleSettings = true;
    // Where the cost table persists; empty: it does not.
    std::filesystem::path costCache;
    // How often the shader files are checked for changes (hot reload); 0:
    // never.
    std::chrono::milliseconds shaderPoll{1000};
    // The frame cache's bound in bytes; 0: no cache, and renders of the
    // same state are not shared either.
    std::size_t frameCacheBytes = 0;
    // Cached frames re-projected to nearby cameras; needs the frame cache.
    ReprojectionConfig reprojection;
    // A render predicted (queue wait plus estimate) to take longer is
    // rendered at the best quality preset predicted to fit, warped from a
    // nearby cached frame when none does, refused as overloaded when
    // neither; empty: no deadline.
    std::optional<double> deadlineMs;

    // Whether frames keep their depth for re-projection.
    [[nodiscard]] bool reprojects() const noexcept {
        return frameCacheBytes > 0 && reprojection.policy != ReprojectPolicy::Off;
    }
};

struct WorkerStatus {
    int worker = 0;
    int deviceIndex = 0;
    std::string device;    // GL_RENDERER, once the context exists
    std::string eglVendor; // EGL_VENDOR of its display, once the context exists
    std::string driver;    // driver name and version from GL_VERSION, likewise
    bool ready = false;
    std::string error; // why the worker could not start, or empty
    std::size_t load = 0;
    std::uint64_t frames = 0;
    std::uint64_t errors = 0;
    double warmupMs = 0.0;
    int encodeThreads = 1;           // threads its JPEG stage encodes a frame with
    std::string shaderError;         // the last shader reload's error, or empty
    std::uint64_t shaderReloads = 0; // successful shader reloads
    std::string sceneError;          // why the last render-scene reload failed here, or empty
    std::uint64_t sceneReloads = 0;  // render scenes swapped in
    std::uint64_t rebuilds = 0;      // rebuilt after losing the context
    bool resetNotification = false;  // the context reports GPU resets
    std::optional<Camera> framing;   // the 16:9 framing camera, once ready
};

// A render scene as the service runs it: the code, its name and which build
// it is (the plugin's content hash; part of the scene version).
struct ServiceScene {
    std::shared_ptr<const RenderScene> scene;
    std::string name;
    std::string build;
};

class RenderService {
public:
    // Starts the workers; each creates its context, uploads the cell and
    // renders a warm-up frame on its own thread. Returns at once.
    // Throws what the scene's schema() throws.
    RenderService(RenderServiceConfig config, ServiceScene scene,
                  std::shared_ptr<const CellData> cell, Metrics& metrics);
    // Stops the workers (see stop()).
    ~RenderService();
    RenderService(const RenderService&) = delete;
    RenderService& operator=(const RenderService&) = delete;

    // Queues `job` for the connection of `mailbox`, replacing its waiting one.
    SubmitResult submit(const std::shared_ptr<RenderMailbox>& mailbox, RenderJob job);
    // The same for a background render (a render job's frame): it does not
    // count as interactive traffic, which lastInteractive() reports and
    // background renders wait for a pause in.
    SubmitResult submitBackground(const std::shared_ptr<RenderMailbox>& mailbox, RenderJob job);
    // When the last interactive render was submitted (the epoch: never).
    [[nodiscard]] std::chrono::steady_clock::time_point lastInteractive() const noexcept;
    // Workers with nothing queued nor rendering, that can take work.
    [[nodiscard]] std::size_t idleWorkers() const;

    // Every worker has rendered its warm-up frame and, with the cost
    // policy, the cost table is built (sampled or read back).
    [[nodiscard]] bool ready() const;
    // Why not ready, for /readyz; empty when ready.
    [[nodiscard]] std::string notReadyReason() const;
    // Every worker failed to start.
    [[nodiscard]] bool failed() const;
    // Blocks until every worker's start-up ended, ready or failed.
    void waitUntilStarted() const;
    // Blocks until ready() (true), or until every worker failed or the
    // service stopped first (false).
    [[nodiscard]] bool waitUntilReady() const;
    // Renders neither queued nor in flight.
    [[nodiscard]] bool idle() const;
    // Refuses new renders with shutting_down from now on; queued ones finish.
    void drain();
    [[nodiscard]] bool draining() const;
    // Answers every render still waiting with shutting_down and joins the
    // workers (after the frames they are rendering are delivered).
    void stop();

    // Workers swap to `cell` between frames.
    void reload(std::shared_ptr<const CellData> cell);
    // Swaps the render scene, all workers or none: each builds a renderer of
    // `scene` beside its current one and warms it up between frames; when
    // every worker succeeded they all swap at their next frame boundary (the
    // frames in flight finish with the old code) and the cost table is timed
    // again; otherwise the old scene serves on. Returns why it failed, or
    // empty. Blocks until the workers have answered.
    ReloadResult reloadScene(ServiceScene scene);
    // The schema of the scene and cell the workers render.
    [[nodiscard]] std::shared_ptr<const ParameterSchema> schema() const;

    [[nodiscard]] std::vector<WorkerStatus> status() const;
    [[nodiscard]] std::size_t workerCount() const noexcept { return mWorkers.size(); }

    // GET /api/costs: the policy, the sampling report and the table.
    [[nodiscard]] std::string costsJson() const;

    // What the balancer knows of a render: the layers it shows (visible with
    // opacity above 0), the pixels it renders and the values of the cost
    // settings, after its quality preset.
    [[nodiscard]] balancer::RequestShape shapeOf(const RenderMessage& message) const;
    // The cost settings, from the schema's frame-cost hints (empty when
    // sampleSettings is off).
    [[nodiscard]] std::vector<balancer::CostSetting> costSettings() const;
    // A hash of what renders the frames besides the data: the parameter
    // schema and every shader file. The cost table persists per scene
    // version; computed when the table is built.
    [[nodiscard]] std::string sceneVersion() const;

    // The frame cache's figures (all zero when it is off).
    [[nodiscard]] FrameCacheStats cacheStats() const;
    [[nodiscard]] bool cacheEnabled() const noexcept { return mFlight != nullptr; }

private:
    // submit() for a connection's render (`rejoining` empty) or for a waiter
    // whose leader went without an answer, placed again only while it is
    // still its connection's latest (`rejoining`: the waiter's submission).
    SubmitResult enqueue(const std::shared_ptr<RenderMailbox>& mailbox, RenderJob job,
                         std::optional<std::uint64_t> rejoining);
    // Whether a render queued with `ticket` is answered by a warp first
    // (--reproject): busy when what waits ahead is over the threshold.
    [[nodiscard]] bool warrantsWarp(const balancer::Dispatcher::Ticket& ticket) const;
    // Under --deadline-ms, sets `job`'s preset to the best predicted to meet
    // it: degraded when lower than asked, late when even the lowest misses.
    struct Deadline {
        bool degraded = false;
        bool late = false;
        balancer::Dispatcher::Ticket forecast; // of the preset chosen
    };
    [[nodiscard]] Deadline fitDeadline(RenderJob& job) const;
    // Drops every cached frame: the data, scene or shaders changed. After the
    // workers were told, so no frame rendered before the change is kept.
    void invalidateCache();
    // The shader watcher's reload: when the shader sources' content (not
    // only their stamps) changed, every worker reloads its programs.
    void reloadShadersIfChanged();
    // The schema and cost settings of `scene` over `cell`; throws what the
    // scene throws.
    void deriveSchema(const ServiceScene& scene, const CellData& cell);

    RenderServiceConfig mConfig;
    Metrics& mMetrics;
    // Guarded by mMutex: what the workers render.
    ServiceScene mScene;
    std::shared_ptr<const CellData> mCell;
    std::shared_ptr<const ParameterSchema> mSchema;
    std::vector<balancer::CostSetting> mCostSettings;
    std::string mSceneVersion;
    std::mutex mSceneMutex; // one render-scene reload at a time
    std::vector<std::string> mLayers;
    float mCellSize = 1.0f;                // the cell's bounding-box diagonal: camera quantisation
    std::unique_ptr<SingleFlight> mFlight; // the frame cache; null when off
    std::unique_ptr<balancer::Dispatcher> mDispatcher;
    std::vector<std::unique_ptr<RenderWorker>> mWorkers;
    std::unique_ptr<CostTableBuilder> mCosts; // after the workers it samples on
    mutable std::mutex mMutex;
    bool mDraining = false;
    std::atomic<std::chrono::steady_clock::rep> mLastInteractive{0}; // time_since_epoch().count()
    bool mStopped = false;
    // Polls the shader files every shaderPoll; stopped first in stop().
    std::unique_ptr<FileWatcher> mShaderWatcher;
};

} // namespace marion::server
