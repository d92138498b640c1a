#pragma once
// What a running marion-server holds besides the state its sessions share
// (ServerState): the listener, the threads that load and reload the
// dataset, the scene plugins' files and the hot-reload watchers. Start-up
// and stop are in RenderServer.cpp, the reloads in HotReload.cpp.

#include "Listener.h"
#include "ServerState.h"

#include <marion/core/FileWatcher.h>
#include <marion/server/RenderServer.h>

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace marion::server {

struct RenderServiceConfig;

struct RenderServer::State : ServerState {
    using ServerState::ServerState;
    std::unique_ptr<Listener> listener;
    std::jthread loader; // the first load of the dataset (run())
    std::atomic<bool> stopping{false};
    // The next version of the dataset, taken under dataMutex by whoever
    // processes one (the first load, an operator's reload, a new data
    // scene, the data watcher) once it processed, so versions are served in
    // the order they are numbered, one apart.
    std::uint64_t nextVersion = 1;
    std::mutex dataMutex;
    std::mutex reloadMutex;
    std::jthread reloader; // an operator's reload (reloadData())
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

    [[nodiscard]] std::shared_ptr<const DataScene> dataScene() const {
        return scenes().data.plugin->dataScene();
    }
    // Under dataMutex: the dataset processed by `scene` as version
    // nextVersion, which counts on only once it processed.
    [[nodiscard]] std::shared_ptr<const CellData> processNextVersion(const DataScene& scene);
    // The dataset record of `cell` under the current render scene.
    [[nodiscard]] std::shared_ptr<const Dataset>
    describe(const CellData& cell, std::uint64_t version,
             std::shared_ptr<const ParameterSchema> schema) const;

    // The first load, on `loader`: processes the dataset, starts the render
    // service and, once it is ready, the watchers; a failure stops the
    // server with exit code 1.
    void loadDataset(RenderServiceConfig serviceConfig);
    // The graceful stop, from any thread (docs/operations.md).
    void requestStop();

    // Under dataMutex, with the service running: the workers swap to `cell`
    // between frames (and drop the frame cache's generation), clients see
    // its version, layers and schema, and the presets are checked again.
    void serve(const std::shared_ptr<const CellData>& cell);
    // The data watcher's way to make a version (LiveCellOptions::process):
    // processed through the data scene and the processed-data cache (layers
    // whose inputs did not change are read back from it), then served when
    // the service runs. Runs on the watcher's thread; throws what processing
    // throws, and the old data serve on.
    std::shared_ptr<const CellData> processWatched();
    // An operator's POST /api/reload: processes the dataset again on
    // `reloader`; refused while draining, loading or already reloading.
    ReloadResult reloadData();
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
    // One read at a time (the watcher, an edit, a reload), so the last
    // read made is the one that serves.
    void loadViews(bool announce);
    std::mutex viewsMutex;
};

} // namespace marion::server
