#pragma once
// What every connection of one server shares: the configuration, the
// metrics, the render service once the data are loaded, the dataset's
// schema and the open WebSocket sessions.

#include "Metrics.h"
#include "OriginPolicy.h"
#include "PresetAuthoring.h"
#include "Protocol.h"
#include "ReloadResult.h"
#include "RenderJobs.h"
#include "RenderService.h"
#include "StaticFiles.h"
#include "Tours.h"
#include "ViewLibrary.h"

#include <marion/codec/VideoCodec.h>
#include <marion/processing/LiveCell.h>
#include <marion/scene/ScenePlugin.h>
#include <marion/server/RenderServer.h>

#include <boost/asio/io_context.hpp>

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_map>

namespace marion::server {

class WebSocketSession;

// The dataset as clients see it; replaced as a whole on reload.
struct Dataset {
    std::string name;
    std::uint64_t version = 1;
    std::shared_ptr<const ParameterSchema> schema;
    std::string schemaJson;
    std::string layersJson; // [{"name","kind"}...]
    std::string sceneJson;  // the render scene: {"name", "build", "timeline"}
};

// The render scene as clients see it: its name, which build, its timeline.
[[nodiscard]] std::string sceneJsonOf(const ScenePlugin& plugin, const RenderScene& scene);
// The record of `cell` as version `version` under `schema` and a scene.
[[nodiscard]] std::shared_ptr<const Dataset>
describeDataset(const CellData& cell, std::uint64_t version,
                std::shared_ptr<const ParameterSchema> schema, std::string sceneJson);
// The unasked "schema" message: the dataset and render scene serving now,
// their layers and parameter schema (docs/protocol.md).
[[nodiscard]] std::string schemaMessageOf(const Dataset& dataset);

// The scene plugins loaded, and how their reloads went.
struct LoadedScenes {
    struct Slot {
        std::shared_ptr<const ScenePlugin> plugin; // serving
        std::string error;                         // why the last reload failed; empty
        std::uint64_t reloads = 0;                 // versions swapped in after the first
        // The last swap: copying and loading the plugin, then building and
        // warming up the new renderers on every worker (render scenes) or
        // processing the dataset (data scenes).
        double loadMs = 0.0;
        double swapMs = 0.0;
    };
    Slot data;
    Slot render;
};

struct ServerState {
    ServerConfig config;
    OriginPolicy origins; // config.allowedOrigins
    Metrics metrics;
    StaticFiles staticFiles;
    ProtocolLimits limits;
    boost::asio::io_context io;

    explicit ServerState(ServerConfig c);

    // The render service, once the data are loaded (null before).
    [[nodiscard]] std::shared_ptr<RenderService> service() const;
    void setService(std::shared_ptr<RenderService> service);

    [[nodiscard]] std::shared_ptr<const Dataset> dataset() const;
    void setDataset(std::shared_ptr<const Dataset> dataset);

    // The presets folder's view presets and stories (null without one).
    [[nodiscard]] std::shared_ptr<const ViewLibrary> views() const;
    void setViews(std::shared_ptr<const ViewLibrary> views);

    TourRegistry tours;

    // The studio's edits of the presets folder (null without --presets).
    std::unique_ptr<PresetAuthoring> authoring;
    // Stories rendered to video in the background (set by the server's run()).
    std::unique_ptr<RenderJobs> renderJobs;

    // The welcome message for the current dataset (rebuilt when it or the
    // workers' readiness changes), with a connection's codec and the
    // warnings its hello earned.
    [[nodiscard]] std::string welcomeJson(const CodecChoice& codec = {}) const;
    // H.264 frames: the encoder's options, or empty when it is off or no
    // encoder opens here (set before the port is taken).
    std::optional<H264Options> h264;

    // /readyz: empty when ready, else why not.
    [[nodiscard]] std::string notReadyReason() const;

    void addSession(WebSocketSession* key, const std::shared_ptr<WebSocketSession>& session);
    void removeSession(WebSocketSession* key);
    [[nodiscard]] std::size_t sessionCount() const;
    [[nodiscard]] std::vector<std::shared_ptr<WebSocketSession>> sessions() const;

    [[nodiscard]] LoadedScenes scenes() const;
    // Changes the scene record under the state's lock.
    void updateScenes(const std::function<void(LoadedScenes&)>& change);

    // Sends `text` to every open WebSocket session.
    void broadcast(const std::string& text) const;

    void setLastError(std::string error);
    [[nodiscard]] std::string lastError() const;

    // Why the last data update was refused (a changed file that does not
    // process, an operator's reload), naming the layer and file; empty once
    // a later one succeeded. The old data serve meanwhile.
    void setDataError(std::string error);
    [[nodiscard]] std::string dataError() const;

    // With --watch-data: the cell that follows its files (null otherwise,
    // and before the first version is processed).
    [[nodiscard]] std::shared_ptr<LiveCell> liveCell() const;
    void setLiveCell(std::shared_ptr<LiveCell> cell);

    std::atomic<bool> draining{false};
    std::atomic<bool> reloading{false};
    std::atomic<bool> dataUpdating{false};     // the data watcher is re-processing
    std::atomic<std::uint64_t> viewReloads{0}; // the presets folder read again after a change
    std::atomic<int> exitCode{0};
    std::string url;
    std::string devicesJson = "[]"; // the EGL devices, for /api/status
    // Operator actions, set by the server: drain stops taking renders;
    // reload starts loading the dataset again and says why it cannot.
    std::function<void()> drain;
    std::function<ReloadResult()> reload;
    // Reads the presets folder again and tells every open connection what it
    // holds now: after an edit through the API.
    std::function<void()> reloadViews;

private:
    mutable std::mutex mMutex;
    std::shared_ptr<RenderService> mService;
    std::shared_ptr<const Dataset> mDataset;
    std::shared_ptr<const ViewLibrary> mViews;
    std::unordered_map<WebSocketSession*, std::weak_ptr<WebSocketSession>> mSessions;
    std::string mLastError;
    std::string mDataError;
    std::shared_ptr<LiveCell> mLiveCell;
    LoadedScenes mScenes;
};

} // namespace marion::server
