#include "Listener.h"
#include "ServerState.h"
#include "ShutdownSequence.h"
#include "WebSocketSession.h"

#include <marion/balancer/Dispatcher.h>
#include <marion/core/Error.h>
#include <marion/core/FileWatcher.h>
#include <marion/gl/Device.h>
#include <marion/scene/ScenePlugin.h>
#include <marion/server/RenderServer.h>

#include <boost/asio/signal_set.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <thread>
#include <tuple>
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

} // namespace

struct RenderServer::State : ServerState {
    using ServerState::ServerState;
    std::unique_ptr<Listener> listener;
    std::thread loader;
    std::atomic<bool> stopping{false};
    // The next version of the dataset, taken under dataMutex by whoever
    // processes one (the first load, an operator's reload, a new data
    // scene, the data watcher) once it processed, so versions are served in
    // the order they are numbered, one apart.
    std::uint64_t nextVersion = 1;
    std::mutex dataMutex;
    std::mutex reloadMutex;
    std::thread reloader;
    // Scene plugins: where they are, where their private copies go, and the
    // watcher that swaps in new builds.
    std::filesystem::path dataSceneFile;
    std::filesystem::path renderSceneFile;
    std::filesystem::path sceneCopies;
    // The hot reloads (--watch-scenes, --watch-presets), started once the
    // service is ready; none after stopWatching().
    std::mutex watchMutex;
    bool watchStopping = false;
    std::vector<std::unique_ptr<FileWatcher>> watchers;

    std::shared_ptr<const DataScene> dataScene() const { return scenes().data.plugin->dataScene(); }

    std::shared_ptr<const CellData> process(const DataScene& scene, std::uint64_t version) const {
        return scene.load({config.manifest, config.cache, version});
    }

    // Under dataMutex, with the service running: the workers swap to `cell`
    // between frames (and drop the frame cache's generation), clients see
    // its version, layers and schema, and the presets are checked again.
    void serve(const std::shared_ptr<const CellData>& cell) {
        const std::shared_ptr<RenderService> running = service();
        running->reload(cell);
        const std::shared_ptr<const Dataset> next =
            describe(*cell, cell->version, running->schema());
        setDataset(next);
        setDataError({});
        broadcast(schemaMessageOf(*next));
        loadViews(true);
    }

    // The data watcher's way to make a version (LiveCellOptions::process):
    // processed through the data scene and the processed-data cache (layers
    // whose inputs did not change are read back from it), then served when
    // the service runs. Runs on the watcher's thread; throws what processing
    // throws, and the old data serve on.
    std::shared_ptr<const CellData> processWatched() {
        const std::lock_guard lock(dataMutex);
        dataUpdating.store(true);
        struct Done {
            std::atomic<bool>& flag;
            ~Done() { flag.store(false); }
        } done{dataUpdating};
        const std::uint64_t version = nextVersion;
        std::shared_ptr<const CellData> cell = process(*dataScene(), version);
        ++nextVersion; // only once it processed: a refused change takes no number
        if (service()) {
            serve(cell);
            spdlog::info("data changed: \"{}\" version {} serving", cell->name, version);
        }
        return cell;
    }

    // The dataset record of `cell` under the current render scene.
    std::shared_ptr<const Dataset> describe(const CellData& cell, std::uint64_t version,
                                            std::shared_ptr<const ParameterSchema> schema) const {
        const std::shared_ptr<const ScenePlugin> plugin = scenes().render.plugin;
        return describeDataset(cell, version, std::move(schema),
                               sceneJsonOf(*plugin, *plugin->renderScene()));
    }

    // Loads the render scene's new build and swaps it in on every worker;
    // the old one serves on when it fails. Runs on the watcher thread.
    void reloadRenderScene();
    // Loads the data scene's new build and processes the dataset with it;
    // the old scene and data serve on when either fails.
    void reloadDataScene();
    // Starts the scene and preset watchers the configuration asks for.
    void startWatching();
    void stopWatching();
    // Reads the presets folder against the current schema and tells every
    // open connection what it holds now (`announce`).
    void loadViews(bool announce);
};

void RenderServer::State::loadViews(bool announce) {
    if (config.presets.empty()) {
        return;
    }
    const std::shared_ptr<const ViewLibrary> previous = views();
    std::shared_ptr<const ViewLibrary> next =
        ViewLibrary::load(config.presets, dataset()->schema, previous.get());
    for (const ViewLibrary::FileError& error : next->errors()) {
        spdlog::error("presets: {}", error.error);
    }
    spdlog::info("presets {}: {} view preset(s), {} story(ies)", config.presets.string(),
                 next->viewCount(), next->storyCount());
    json message = json::parse(next->listJson());
    setViews(std::move(next));
    if (announce) {
        viewReloads.fetch_add(1);
        message["type"] = "views";
        broadcast(message.dump(-1, ' ', false, json::error_handler_t::replace));
    }
}

void RenderServer::State::reloadRenderScene() {
    const std::shared_ptr<RenderService> running = service();
    const auto start = std::chrono::steady_clock::now();
    const auto failed = [this](const std::string& why) {
        spdlog::error("render scene not swapped in, the previous version serves on: {}", why);
        updateScenes([&](LoadedScenes& s) { s.render.error = why; });
    };
    std::shared_ptr<const ScenePlugin> plugin;
    std::shared_ptr<const RenderScene> scene;
    try {
        plugin = ScenePlugin::load(renderSceneFile, sceneCopies);
        scene = plugin->renderScene();
    } catch (const std::exception& error) {
        failed(error.what());
        return;
    }
    const auto loaded = std::chrono::steady_clock::now();
    const ReloadResult swap = running->reloadScene({scene, plugin->name(), plugin->contentHash()});
    const auto swapped = std::chrono::steady_clock::now();
    if (!swap.ok()) {
        failed("scene plugin " + renderSceneFile.string() + ": " + swap.why());
        return;
    }
    updateScenes([&](LoadedScenes& s) {
        s.render.plugin = plugin;
        s.render.error.clear();
        ++s.render.reloads;
        s.render.loadMs = std::chrono::duration<double, std::milli>(loaded - start).count();
        s.render.swapMs = std::chrono::duration<double, std::milli>(swapped - loaded).count();
    });
    // The clients' schema follows: the next requests are checked against
    // it, and every open connection is told.
    const std::shared_ptr<const Dataset> old = dataset();
    auto next = std::make_shared<Dataset>(*old);
    next->schema = running->schema();
    next->schemaJson = next->schema->toJson();
    next->sceneJson = sceneJsonOf(*plugin, *scene);
    setDataset(next);
    broadcast(schemaMessageOf(*next));
    loadViews(true); // checked against the new schema
    spdlog::info("render scene \"{}\" build {} swapped in on every worker in {:.0f} ms",
                 plugin->name(), plugin->contentHash(),
                 std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                     .count());
}

void RenderServer::State::reloadDataScene() {
    const auto failed = [this](const std::string& why) {
        spdlog::error("data scene not swapped in, the previous version and its data serve on: {}",
                      why);
        updateScenes([&](LoadedScenes& s) { s.data.error = why; });
    };
    std::uint64_t version = 0;
    {
        // Held only to claim the reload: processing takes a while, and the
        // operator's /api/reload must be answered meanwhile.
        const std::lock_guard lock(reloadMutex);
        if (reloading.exchange(true)) {
            failed("a dataset reload was running; touch the file again once it is done");
            return;
        }
    }
    try {
        const std::lock_guard processing(dataMutex);
        version = nextVersion;
        const auto start = std::chrono::steady_clock::now();
        std::shared_ptr<const ScenePlugin> plugin = ScenePlugin::load(dataSceneFile, sceneCopies);
        const auto loaded = std::chrono::steady_clock::now();
        std::shared_ptr<const CellData> cell = process(*plugin->dataScene(), version);
        ++nextVersion;
        const auto processed = std::chrono::steady_clock::now();
        // The new scene first: serve() describes the cell with it, and the
        // data watcher processes with it from now on.
        updateScenes([&](LoadedScenes& s) {
            s.data.plugin = plugin;
            s.data.error.clear();
            s.data.loadMs = std::chrono::duration<double, std::milli>(loaded - start).count();
            s.data.swapMs = std::chrono::duration<double, std::milli>(processed - loaded).count();
        });
        serve(cell);
        // Counted once the new dataset is what clients see: a status that
        // shows the reload shows its version too.
        updateScenes([&](LoadedScenes& s) { ++s.data.reloads; });
        spdlog::info("data scene \"{}\" build {} swapped in: \"{}\" version {}", plugin->name(),
                     plugin->contentHash(), cell->name, version);
    } catch (const std::exception& error) {
        failed(error.what());
    }
    reloading.store(false);
}

void RenderServer::State::startWatching() {
    const auto every = [](double seconds) {
        return std::chrono::milliseconds(static_cast<std::int64_t>(std::lround(seconds * 1000.0)));
    };
    const auto stampsOf = [](std::filesystem::path file) {
        return [file = std::move(file)] {
            FileStamps stamps;
            stamps.add(file);
            return stamps;
        };
    };
    // A scene plugin is loaded once the file has settled (a linker still
    // writing it is not caught half-way), and only while the service runs.
    const auto sceneReload = [this](const std::filesystem::path& file, const char* what,
                                    void (State::*swapIn)()) {
        return [this, file, what, swapIn](const FileStamps&) {
            if (!service() || draining.load()) {
                return false; // offered again at the next poll
            }
            spdlog::info("{} scene {} changed; loading the new build", what, file.string());
            (this->*swapIn)();
            return true;
        };
    };
    const std::lock_guard lock(watchMutex);
    if (watchStopping) {
        return;
    }
    if (config.watchScenes > 0.0) {
        for (const auto& [file, what, swapIn] :
             {std::tuple{renderSceneFile, "render", &State::reloadRenderScene},
              std::tuple{dataSceneFile, "data", &State::reloadDataScene}}) {
            watchers.push_back(
                std::make_unique<FileWatcher>(every(config.watchScenes), stampsOf(file),
                                              sceneReload(file, what, swapIn), stampsOf(file)()));
        }
    }
    if (!config.presets.empty() && config.watchPresets > 0.0) {
        // Every *.json of the folder: a change that has stayed the same for
        // one poll is read (an editor still writing is not caught half-way).
        const auto presets = [folder = config.presets] {
            FileStamps stamps;
            stamps.addFiles(folder, ".json");
            return stamps;
        };
        watchers.push_back(std::make_unique<FileWatcher>(
            every(config.watchPresets), presets,
            [this](const FileStamps&) {
                spdlog::info("presets folder {} changed; reading it again",
                             config.presets.string());
                loadViews(true);
                return true;
            },
            presets()));
    }
}

void RenderServer::State::stopWatching() {
    std::vector<std::unique_ptr<FileWatcher>> running;
    {
        const std::lock_guard lock(watchMutex);
        watchStopping = true;
        running = std::move(watchers);
    }
    for (const auto& watcher : running) {
        watcher->requestStop();
    }
    running.clear(); // joins them, after a reload under way
}

RenderServer::RenderServer(ServerConfig config) {
    config.validate();
    mState = std::make_shared<State>(std::move(config));
}

RenderServer::~RenderServer() {
    mState->stopWatching();
    mState->setLiveCell(nullptr);
    if (mState->loader.joinable()) {
        mState->loader.join();
    }
    if (mState->reloader.joinable()) {
        mState->reloader.join();
    }
}

void RenderServer::requestStop() {
    State& state = *mState;
    net::post(state.io, [&state] {
        if (state.stopping.exchange(true)) {
            return;
        }
        spdlog::info("stopping: no new connections or renders; finishing queued work");
        state.draining.store(true);
        if (const auto live = state.liveCell()) {
            live->stopWatching(); // a re-processing under way ends; run() waits for it
        }
        state.listener->close();
        if (const auto service = state.service()) {
            service->drain();
        }
        std::make_shared<ShutdownSequence>(state, state.config.drainTimeout, [&state] {
            return state.loader.joinable() && state.exitCode.load() == 0;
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
            list.push_back({{"index", device.index},
                            {"egl_vendor", device.eglVendor},
                            {"drm", device.drmPath.empty() ? json(nullptr) : json(device.drmPath)},
                            {"software", device.software},
                            {"selected", std::find(selected.begin(), selected.end(),
                                                   device.index) != selected.end()}});
        }
        state.devicesJson = list.dump();
    }
    warnWhenNoGpu(devices, selected);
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
        const std::lock_guard lock(state.reloadMutex);
        if (state.draining.load()) {
            return ReloadResult::refused("the server is draining");
        }
        if (!state.service()) {
            return ReloadResult::refused("the dataset is still loading");
        }
        if (state.reloading.exchange(true)) {
            return ReloadResult::refused("a reload is already running");
        }
        if (state.reloader.joinable()) {
            state.reloader.join();
        }
        state.reloader = std::thread([&state] {
            try {
                const std::lock_guard processing(state.dataMutex);
                const std::uint64_t version = state.nextVersion;
                std::shared_ptr<const CellData> cell = state.process(*state.dataScene(), version);
                ++state.nextVersion;
                if (state.service()) {
                    state.serve(cell);
                }
                spdlog::info("reloaded \"{}\" as version {}", cell->name, version);
            } catch (const std::exception& e) {
                spdlog::error("reload failed, keeping the current dataset: {}", e.what());
                state.setLastError(std::string("reload failed: ") + e.what());
                state.setDataError(e.what());
            }
            state.reloading.store(false);
        });
        return ReloadResult::done();
    };

    state.listener->start();
    onListening(state.url);

    // The data load in the background, so /healthz and /readyz answer at once.
    state.loader = std::thread([this, &state, serviceConfig = std::move(serviceConfig)]() mutable {
        try {
            const auto start = std::chrono::steady_clock::now();
            std::shared_ptr<const CellData> cell;
            std::shared_ptr<LiveCell> live;
            if (state.config.watchData) {
                // The first version through the watcher's own path, so that
                // it knows the files as they were when they were read.
                LiveCellOptions options;
                options.pollInterval = std::chrono::milliseconds(
                    static_cast<std::int64_t>(std::lround(*state.config.watchData * 1000.0)));
                options.process = [&state](const std::filesystem::path&, std::uint64_t) {
                    return state.processWatched();
                };
                live = std::make_shared<LiveCell>(state.config.manifest, std::move(options));
                live->onError([&state](const std::string& why) { state.setDataError(why); });
                cell = live->current();
            } else {
                const std::lock_guard processing(state.dataMutex);
                cell = state.process(*state.dataScene(), state.nextVersion++);
            }
            spdlog::info(
                "dataset \"{}\" processed in {:.1f} s", cell->name,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
            const std::shared_ptr<const ScenePlugin> render = state.scenes().render.plugin;
            auto service = std::make_shared<RenderService>(
                std::move(serviceConfig),
                ServiceScene{render->renderScene(), render->name(), render->contentHash()}, cell,
                state.metrics);
            state.setDataset(state.describe(*cell, cell->version, service->schema()));
            state.setService(service);
            state.loadViews(false); // against the schema of the processed cell
            if (!service->waitUntilReady() && !service->failed()) {
                return; // stopped before it was ready: nothing to start
            }
            if (service->failed()) {
                std::string why;
                for (const WorkerStatus& worker : service->status()) {
                    why += "\n  worker " + std::to_string(worker.worker) + ": " + worker.error;
                }
                spdlog::error("no render worker could start:{}", why);
                state.setLastError("no render worker could start:" + why);
                state.exitCode.store(1);
                requestStop();
                return;
            }
            spdlog::info("ready: {} worker(s)", service->workerCount());
            state.startWatching();
            if (live) {
                state.setLiveCell(live);
                if (!state.stopping.load()) {
                    live->startWatching();
                    spdlog::info("watching {} and the files it names every {} s",
                                 state.config.manifest.string(), *state.config.watchData);
                }
            }
        } catch (const std::exception& e) {
            spdlog::error("the dataset could not be loaded: {}", e.what());
            state.setLastError(std::string("the dataset could not be loaded: ") + e.what());
            state.exitCode.store(1);
            requestStop();
        }
    });

    std::vector<std::thread> threads;
    for (int i = 1; i < config.ioThreads; ++i) {
        threads.emplace_back([&state] { state.io.run(); });
    }
    state.io.run();
    for (std::thread& thread : threads) {
        thread.join();
    }
    if (state.loader.joinable()) {
        state.loader.join();
    }
    state.stopWatching();
    state.setLiveCell(nullptr); // joins the data watcher
    if (state.reloader.joinable()) {
        state.reloader.join();
    }
    if (const auto service = state.service()) {
        service->stop();
    }
    state.setService(nullptr);
    std::error_code ignored;
    std::filesystem::remove_all(state.sceneCopies, ignored);
    spdlog::info("stopped");
    return state.exitCode.load();
}

} // namespace marion::server
