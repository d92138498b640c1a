// marion-server's start-up and stop: everything a typo can break is checked
// before the port is taken, the dataset loads in the background while
// /healthz answers, and a signal starts the graceful stop.

#include "RenderServerState.h"
#include "ShutdownSequence.h"

#include <marion/core/Error.h>
#include <marion/gl/Device.h>
#include <marion/scene/ScenePlugin.h>

#include <boost/asio/signal_set.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <thread>
#include <unistd.h>
#include <utility>

namespace marion::server {

namespace net = boost::asio;
using nlohmann::json;

// ---- RenderServer ----------------------------------------------------------

namespace {

// Threads per worker for the JPEG stage when --encode-threads is 0: twice
// the machine's cores shared among the workers, 1..4. Twice, because a
// woken helper is not always put on an idle core at once (measured on a
// 2-core VM: 2 threads gave 0.74-0.77 of tjbench's throughput at 640x360, 4
// gave 1.09-1.26); strips are claimed as threads come, so a late helper
// costs the frame nothing. At most 4: more strips add set-up for little
// (bench/README.md, "The JPEG stage against tjbench").
int defaultEncodeThreads(int workers) {
    const unsigned cores = std::max(1U, std::thread::hardware_concurrency());
    const auto share = static_cast<int>(2 * cores / static_cast<unsigned>(std::max(1, workers)));
    return std::clamp(share, 1, 4);
}

// A GPU was given (the NVIDIA container runtime or the Kubernetes device
// plugin set NVIDIA_VISIBLE_DEVICES and mounted the driver's device nodes)
// but every device selected is a software rasteriser: the frames will come,
// slowly, from the CPU. Said loudly, with the usual causes, instead of being
// found in the frame times. The variable alone (the image sets it) with no
// device nodes is a container started without a GPU: said once, quietly.
void warnWhenNoGpu(const std::vector<DeviceInfo>& devices, const std::vector<int>& selected) {
    const char* visible = std::getenv("NVIDIA_VISIBLE_DEVICES");
    const bool asked = visible != nullptr && *visible != '\0' &&
                       std::string_view(visible) != "void" && std::string_view(visible) != "none";
    std::error_code error;
    const bool given = asked && std::filesystem::exists("/dev/nvidiactl", error);
    const bool software = std::all_of(selected.begin(), selected.end(), [&](int index) {
        return devices[static_cast<std::size_t>(index)].software;
    });
    if (given && software) {
        spdlog::warn(
            "A GPU WAS REQUESTED (NVIDIA_VISIBLE_DEVICES={}) BUT ONLY A SOFTWARE "
            "RASTERISER WAS FOUND: every frame is rendered on the CPU. Check that the "
            "NVIDIA EGL vendor file is installed "
            "(/usr/share/glvnd/egl_vendor.d/10_nvidia.json), that the container has "
            "the driver's graphics capability (NVIDIA_DRIVER_CAPABILITIES=graphics,utility) "
            "and that marion-server --list-devices shows the GPU",
            visible);
    } else if (asked && software) {
        spdlog::info("NVIDIA_VISIBLE_DEVICES={} but no NVIDIA device nodes (/dev/nvidiactl): "
                     "rendering on the CPU (run the container with --gpus all for the GPU)",
                     visible);
    }
}

// The H.264 encoder --h264-encoder asks for, found on this machine: empty
// when off; "auto" without any encoder serves JPEG only, with a warning;
// a named encoder that does not open here stops the start, saying why.
std::optional<H264Options> h264Options(const ServerConfig& config) {
    if (config.h264Encoder == "off") {
        spdlog::info("H.264: off (--h264-encoder off); frames are JPEG");
        return std::nullopt;
    }
    const std::vector<std::string> available = H264Encoder::available();
    if (config.h264Encoder == "auto") {
        if (available.empty()) {
            spdlog::warn("H.264: no encoder opens here (neither h264_nvenc nor libx264); frames "
                         "are JPEG");
            return std::nullopt;
        }
        spdlog::info("H.264: {} (--h264-encoder auto, preset {})", available.front(),
                     config.h264Preset);
    } else if (std::find(available.begin(), available.end(), config.h264Encoder) ==
               available.end()) {
        throw ConfigError("--h264-encoder " + config.h264Encoder +
                          ": that encoder does not open on this machine (" +
                          (config.h264Encoder == "h264_nvenc"
                               ? std::string("no NVIDIA encoder or driver")
                               : std::string("libavcodec lacks it")) +
                          "); use auto, another encoder, or off");
    }
    return H264Options{.encoder = config.h264Encoder, .preset = config.h264Preset};
}

} // namespace

std::shared_ptr<const CellData> RenderServer::State::processNextVersion(const DataScene& scene) {
    std::shared_ptr<const CellData> cell = scene.load({config.manifest, config.cache, nextVersion});
    ++nextVersion; // only once it processed: a refused change takes no number
    return cell;
}

std::shared_ptr<const Dataset>
RenderServer::State::describe(const CellData& cell, std::uint64_t version,
                              std::shared_ptr<const ParameterSchema> schema) const {
    const std::shared_ptr<const ScenePlugin> plugin = scenes().render.plugin;
    return describeDataset(cell, version, std::move(schema),
                           sceneJsonOf(*plugin, *plugin->renderScene()));
}

void RenderServer::State::loadDataset(RenderServiceConfig serviceConfig) {
    try {
        const auto start = std::chrono::steady_clock::now();
        std::shared_ptr<const CellData> cell;
        std::shared_ptr<LiveCell> live;
        if (config.watchData) {
            // The first version through the watcher's own path, so that
            // it knows the files as they were when they were read.
            LiveCellOptions options;
            options.pollInterval = std::chrono::milliseconds(
                static_cast<std::int64_t>(std::lround(*config.watchData * 1000.0)));
            options.process = [this](const std::filesystem::path&, std::uint64_t) {
                return processWatched();
            };
            live = std::make_shared<LiveCell>(config.manifest, std::move(options));
            live->onError([this](const std::string& why) { setDataError(why); });
            cell = live->current();
        } else {
            const std::lock_guard processing(dataMutex);
            cell = processNextVersion(*dataScene());
        }
        spdlog::info(
            "dataset \"{}\" processed in {:.1f} s", cell->name,
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
        const std::shared_ptr<const ScenePlugin> render = scenes().render.plugin;
        auto service = std::make_shared<RenderService>(
            std::move(serviceConfig),
            ServiceScene{render->renderScene(), render->name(), render->contentHash()}, cell,
            metrics);
        setDataset(describe(*cell, cell->version, service->schema()));
        setService(service);
        loadViews(false); // against the schema of the processed cell
        if (!service->waitUntilReady() && !service->failed()) {
            return; // stopped before it was ready: nothing to start
        }
        if (service->failed()) {
            std::string why;
            for (const WorkerStatus& worker : service->status()) {
                why += "\n  worker " + std::to_string(worker.worker) + ": " + worker.error;
            }
            spdlog::error("no render worker could start:{}", why);
            setLastError("no render worker could start:" + why);
            exitCode.store(1);
            requestStop();
            return;
        }
        spdlog::info("ready: {} worker(s)", service->workerCount());
        startWatching();
        if (live) {
            setLiveCell(live);
            if (!stopping.load()) {
                live->startWatching();
                spdlog::info("watching {} and the files it names every {} s",
                             config.manifest.string(), *config.watchData);
            }
        }
    } catch (const std::exception& e) {
        spdlog::error("the dataset could not be loaded: {}", e.what());
        setLastError(std::string("the dataset could not be loaded: ") + e.what());
        exitCode.store(1);
        requestStop();
    }
}

RenderServer::RenderServer(ServerConfig config) {
    config.validate();
    mState = std::make_shared<State>(std::move(config));
}

RenderServer::~RenderServer() {
    mState->stopWatching();
    mState->setLiveCell(nullptr);
    mState->loader = {}; // joined
    mState->reloader = {};
}

void RenderServer::requestStop() {
    mState->requestStop();
}

void RenderServer::State::requestStop() {
    net::post(io, [this] {
        if (stopping.exchange(true)) {
            return;
        }
        spdlog::info("stopping: no new connections or renders; finishing queued work");
        draining.store(true);
        if (const auto live = liveCell()) {
            live->stopWatching(); // a re-processing under way ends; run() waits for it
        }
        listener->close();
        if (renderJobs) {
            renderJobs->stop(); // the running job fails "the server stopped"
        }
        if (const auto running = service()) {
            running->drain();
        }
        std::make_shared<ShutdownSequence>(*this, config.drainTimeout, [this] {
            return loader.joinable() && exitCode.load() == 0;
        })->start();
    });
}

int RenderServer::run(const std::function<void(const std::string&)>& onListening) {
    State& state = *mState;
    const ServerConfig& config = state.config;

    // Everything a typo can break is checked before the port is taken.
    const std::vector<DeviceInfo> devices = enumerateDevices(false);
    const std::vector<int> selected = parseDeviceSelection(config.gpus, devices);
    {
        json list = json::array();
        for (const DeviceInfo& device : devices) {
            // egl_vendor: filled in by /api/status from the workers' contexts
            // (listing opens no display).
            list.push_back({{"index", device.index},
                            {"drm", device.drmPath.empty() ? json(nullptr) : json(device.drmPath)},
                            {"software", device.software},
                            {"selected", std::find(selected.begin(), selected.end(),
                                                   device.index) != selected.end()}});
        }
        state.devicesJson = list.dump();
    }
    warnWhenNoGpu(devices, selected);
    state.h264 = h264Options(config);
    const int workerCount = config.workers > 0 ? config.workers : static_cast<int>(selected.size());
    RenderServiceConfig serviceConfig;
    for (int i = 0; i < workerCount; ++i) {
        serviceConfig.devices.push_back(selected[static_cast<std::size_t>(i) % selected.size()]);
    }
    serviceConfig.shaders = config.shaders.empty() ? ShaderLibrary::defaultRoot() : config.shaders;
    serviceConfig.defaultQuality = config.jpegQuality;
    serviceConfig.encodeThreads =
        config.encodeThreads > 0 ? config.encodeThreads : defaultEncodeThreads(workerCount);
    serviceConfig.maxLoadPerWorker = config.maxQueuePerWorker;
    serviceConfig.policy = config.balancer;
    serviceConfig.sampleViewpoints = config.sampleViews;
    serviceConfig.sampleRepetitions = config.sampleRepeats;
    serviceConfig.sampleSettings = config.sampleCostSettings;
    serviceConfig.shaderPoll = std::chrono::milliseconds(
        static_cast<std::int64_t>(std::lround(config.watchShaders * 1000.0)));
    serviceConfig.costCache = config.costCache;
    serviceConfig.frameCacheBytes = static_cast<std::size_t>(config.frameCacheMb * 1024.0 * 1024.0);
    serviceConfig.reprojection.policy = *parseReprojectPolicy(config.reproject); // validated
    serviceConfig.reprojection.waitMs = config.reprojectWaitMs;
    serviceConfig.reprojection.maxDegrees = config.reprojectMaxDeg;
    serviceConfig.reprojection.maxDolly = config.reprojectMaxDolly;
    serviceConfig.deadlineMs = config.deadlineMs;
    // The scenes: loaded (from private copies, so the files can be rebuilt
    // while they serve) and checked before the port is taken.
    state.dataSceneFile =
        config.dataScene.empty() ? ScenePlugin::defaultDataScene() : config.dataScene;
    state.renderSceneFile =
        config.renderScene.empty() ? ScenePlugin::defaultRenderScene() : config.renderScene;
    state.sceneCopies =
        std::filesystem::temp_directory_path() / ("marion-scenes-" + std::to_string(getpid()));
    {
        std::shared_ptr<const ScenePlugin> data =
            ScenePlugin::load(state.dataSceneFile, state.sceneCopies);
        std::shared_ptr<const ScenePlugin> render =
            ScenePlugin::load(state.renderSceneFile, state.sceneCopies);
        (void)data->dataScene(); // each of its own kind
        (void)render->renderScene();
        state.updateScenes([&](LoadedScenes& s) {
            s.data.plugin = std::move(data);
            s.render.plugin = std::move(render);
        });
    }
    {
        const std::shared_ptr<const CellData> layers =
            state.dataScene()->layers({config.manifest, {}, 1});
        state.setDataset(state.describe(
            *layers, 1, state.scenes().render.plugin->renderScene()->schema(*layers)));
        // Read before the port is taken: the first welcome lists them.
        state.loadViews(false);
    }

    // Render jobs: their own folder (a temporary one unless given), emptied.
    const bool ownJobsFolder = config.renderJobsDir.empty();
    const std::filesystem::path jobsFolder =
        ownJobsFolder ? std::filesystem::temp_directory_path() /
                            ("marion-render-jobs-" + std::to_string(::getpid()))
                      : config.renderJobsDir;
    {
        RenderJobLimits limits;
        limits.maxWidth = config.maxWidth;
        limits.maxHeight = config.maxHeight;
        limits.retention = std::chrono::seconds(static_cast<long long>(config.renderJobRetention));
        state.renderJobs = std::make_unique<RenderJobs>(
            jobsFolder, limits, [&state] { return state.service(); },
            [&state] { return state.views(); });
    }

    state.listener = std::make_unique<Listener>(state);
    state.url = state.listener->listen(config.host, config.port);

    net::signal_set signals(state.io, SIGINT, SIGTERM);
    signals.async_wait([this](boost::beast::error_code e, int signal) {
        if (!e) {
            spdlog::info("signal {}: stopping gracefully", signal);
            requestStop();
        }
    });

    state.drain = [&state] {
        state.draining.store(true);
        if (const auto service = state.service()) {
            service->drain();
        }
    };
    state.reload = [&state] {
        return state.reloadData();
    };
    state.reloadViews = [&state] {
        state.loadViews(true);
    };

    state.listener->start();
    onListening(state.url);

    // The data load in the background, so /healthz and /readyz answer at once.
    state.loader = std::jthread([&state, serviceConfig = std::move(serviceConfig)]() mutable {
        state.loadDataset(std::move(serviceConfig));
    });

    {
        std::vector<std::jthread> threads;
        for (int i = 1; i < config.ioThreads; ++i) {
            threads.emplace_back([&state] { state.io.run(); });
        }
        state.io.run();
    }                  // joins the other network threads
    state.loader = {}; // joined
    state.stopWatching();
    state.setLiveCell(nullptr); // joins the data watcher
    state.reloader = {};
    state.renderJobs->stop();
    if (const auto service = state.service()) {
        service->stop();
    }
    state.setService(nullptr);
    std::error_code ignored;
    std::filesystem::remove_all(state.sceneCopies, ignored);
    if (ownJobsFolder) {
        std::filesystem::remove_all(jobsFolder, ignored);
    }
    spdlog::info("stopped");
    return state.exitCode.load();
}

} // namespace marion::server
