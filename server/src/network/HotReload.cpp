// The server's hot reloads (docs/operations.md): a new version of the
// dataset (an operator's reload, the data watcher, a new data-scene build),
// a new render-scene build swapped in on every worker, and the presets
// folder read again. What fails leaves the previous version serving.

#include "RenderServerState.h"

#include <marion/core/FileWatcher.h>
#include <marion/scene/ScenePlugin.h>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <tuple>

namespace marion::server {

using nlohmann::json;

void RenderServer::State::serve(const std::shared_ptr<const CellData>& cell) {
    const std::shared_ptr<RenderService> running = service();
    running->reload(cell);
    const std::shared_ptr<const Dataset> next = describe(*cell, cell->version, running->schema());
    setDataset(next);
    setDataError({});
    broadcast(schemaMessageOf(*next));
    loadViews(true);
}

std::shared_ptr<const CellData> RenderServer::State::processWatched() {
    const std::lock_guard lock(dataMutex);
    dataUpdating.store(true);
    struct Done {
        std::atomic<bool>& flag;
        ~Done() { flag.store(false); }
    } done{dataUpdating};
    std::shared_ptr<const CellData> cell = processNextVersion(*dataScene());
    if (service()) {
        serve(cell);
        spdlog::info("data changed: \"{}\" version {} serving", cell->name, cell->version);
    }
    return cell;
}

ReloadResult RenderServer::State::reloadData() {
    const std::lock_guard lock(reloadMutex);
    if (draining.load()) {
        return ReloadResult::refused("the server is draining");
    }
    if (!service()) {
        return ReloadResult::refused("the dataset is still loading");
    }
    if (reloading.exchange(true)) {
        return ReloadResult::refused("a reload is already running");
    }
    reloader = std::jthread([this] {
        try {
            const std::lock_guard processing(dataMutex);
            std::shared_ptr<const CellData> cell = processNextVersion(*dataScene());
            if (service()) {
                serve(cell);
            }
            spdlog::info("reloaded \"{}\" as version {}", cell->name, cell->version);
        } catch (const std::exception& e) {
            spdlog::error("reload failed, keeping the current dataset: {}", e.what());
            setLastError(std::string("reload failed: ") + e.what());
            setDataError(e.what());
        }
        reloading.store(false);
    });
    return ReloadResult::done();
}

void RenderServer::State::loadViews(bool announce) {
    if (config.presets.empty()) {
        return;
    }
    const std::lock_guard lock(viewsMutex);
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
        const auto start = std::chrono::steady_clock::now();
        std::shared_ptr<const ScenePlugin> plugin = ScenePlugin::load(dataSceneFile, sceneCopies);
        const auto loaded = std::chrono::steady_clock::now();
        std::shared_ptr<const CellData> cell = processNextVersion(*plugin->dataScene());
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
                     plugin->contentHash(), cell->name, cell->version);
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

} // namespace marion::server
