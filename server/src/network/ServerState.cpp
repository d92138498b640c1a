#include "ServerState.h"
#include "WebSocketSession.h"

#include <marion/scene/QualityPreset.h>

#include <nlohmann/json.hpp>

#include <utility>

namespace marion::server {

using nlohmann::json;

std::string sceneJsonOf(const ScenePlugin& plugin, const RenderScene& scene) {
    json timeline = nullptr;
    if (const std::optional<SceneTimeline> t = scene.timeline()) {
        timeline = {{"start", t->start}, {"duration", t->duration}};
    }
    return json{{"name", plugin.name()}, {"build", plugin.contentHash()}, {"timeline", timeline}}
        .dump();
}

std::shared_ptr<const Dataset> describeDataset(const CellData& cell, std::uint64_t version,
                                               std::shared_ptr<const ParameterSchema> schema,
                                               std::string sceneJson) {
    auto dataset = std::make_shared<Dataset>();
    dataset->name = cell.name;
    dataset->version = version;
    dataset->schema = std::move(schema);
    dataset->schemaJson = dataset->schema->toJson();
    json layers = json::array();
    for (const CellLayer& layer : cell.layers) {
        layers.push_back({{"name", layer.name}, {"kind", layerKindName(layer.kind)}});
    }
    dataset->layersJson = layers.dump();
    dataset->sceneJson = std::move(sceneJson);
    return dataset;
}

std::string schemaMessageOf(const Dataset& dataset) {
    return json{{"type", "schema"},
                {"dataset", {{"name", dataset.name}, {"version", dataset.version}}},
                {"layers", json::parse(dataset.layersJson)},
                {"scene", json::parse(dataset.sceneJson)},
                {"schema", json::parse(dataset.schemaJson)}}
        .dump(-1, ' ', false, json::error_handler_t::replace);
}

ServerState::ServerState(ServerConfig c)
    : config(std::move(c))
    , origins(config.allowedOrigins)
    , staticFiles(config.webRoot)
    , limits{config.maxWidth, config.maxHeight, config.maxPixels}
    , authoring(config.presets.empty() ? nullptr
                                       : std::make_unique<PresetAuthoring>(config.presets)) {}

std::shared_ptr<RenderService> ServerState::service() const {
    const std::lock_guard lock(mMutex);
    return mService;
}

void ServerState::setService(std::shared_ptr<RenderService> service) {
    const std::lock_guard lock(mMutex);
    mService = std::move(service);
}

std::shared_ptr<const Dataset> ServerState::dataset() const {
    const std::lock_guard lock(mMutex);
    return mDataset;
}

void ServerState::setDataset(std::shared_ptr<const Dataset> dataset) {
    const std::lock_guard lock(mMutex);
    mDataset = std::move(dataset);
}

std::shared_ptr<const ViewLibrary> ServerState::views() const {
    const std::lock_guard lock(mMutex);
    return mViews;
}

void ServerState::setViews(std::shared_ptr<const ViewLibrary> views) {
    const std::lock_guard lock(mMutex);
    mViews = std::move(views);
}

std::string ServerState::welcomeJson(const CodecChoice& codec) const {
    const auto set = dataset();
    json presets = json::array();
    for (const QualityPreset preset :
         {QualityPreset::Low, QualityPreset::Medium, QualityPreset::High}) {
        const QualitySettings s = qualitySettings(preset);
        presets.push_back({{"name", qualityPresetName(preset)},
                           {"resolution_scale", s.resolutionScale},
                           {"ao_samples", s.aoSamples},
                           {"dof_samples", s.dofSamples},
                           {"volume_step_um", s.volumeStepUm},
                           {"jpeg_quality", s.jpegQuality}});
    }
    json welcome = {{"type", "welcome"},
                    {"protocol", PROTOCOL_VERSION},
                    {"dataset", {{"name", set->name}, {"version", set->version}}},
                    {"layers", json::parse(set->layersJson)},
                    {"scene", json::parse(set->sceneJson)},
                    {"schema", json::parse(set->schemaJson)},
                    {"presets", presets},
                    {"view_presets", json::array()},
                    {"stories", json::array()},
                    {"limits",
                     {{"max_width", config.maxWidth},
                      {"max_height", config.maxHeight},
                      {"max_pixels", config.maxPixels},
                      {"max_message_bytes", config.maxMessageBytes},
                      {"max_renders_per_second", config.maxRenderRate},
                      {"idle_timeout_s", config.idleTimeout.count()}}},
                    {"codecs", h264 ? json::array({"jpeg", "h264"}) : json::array({"jpeg"})},
                    {"codec", frameCodecName(codec.codec)}};
    if (!codec.warnings.empty()) {
        welcome["warnings"] = codec.warnings;
    }
    if (const auto library = views()) {
        const json listed = json::parse(library->listJson());
        welcome["view_presets"] = listed["view_presets"];
        welcome["stories"] = listed["stories"];
    }
    if (const auto running = service()) {
        for (const WorkerStatus& worker : running->status()) {
            if (worker.framing) {
                welcome["camera"] = json::parse(cameraJson(*worker.framing));
                break;
            }
        }
    }
    return welcome.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string ServerState::notReadyReason() const {
    if (draining.load()) {
        return "draining: the server takes no more renders";
    }
    const auto running = service();
    if (!running) {
        return "loading and processing the dataset";
    }
    return running->notReadyReason();
}

void ServerState::addSession(WebSocketSession* key,
                             const std::shared_ptr<WebSocketSession>& session) {
    const std::lock_guard lock(mMutex);
    mSessions[key] = session;
}

void ServerState::removeSession(WebSocketSession* key) {
    const std::lock_guard lock(mMutex);
    mSessions.erase(key);
}

std::size_t ServerState::sessionCount() const {
    const std::lock_guard lock(mMutex);
    return mSessions.size();
}

std::vector<std::shared_ptr<WebSocketSession>> ServerState::sessions() const {
    const std::lock_guard lock(mMutex);
    std::vector<std::shared_ptr<WebSocketSession>> result;
    for (const auto& [key, weak] : mSessions) {
        if (auto session = weak.lock()) {
            result.push_back(std::move(session));
        }
    }
    return result;
}

LoadedScenes ServerState::scenes() const {
    const std::lock_guard lock(mMutex);
    return mScenes;
}

void ServerState::updateScenes(const std::function<void(LoadedScenes&)>& change) {
    const std::lock_guard lock(mMutex);
    change(mScenes);
}

void ServerState::broadcast(const std::string& text) const {
    for (const auto& session : sessions()) {
        session->sendText(text);
    }
}

void ServerState::setLastError(std::string error) {
    const std::lock_guard lock(mMutex);
    mLastError = std::move(error);
}

std::string ServerState::lastError() const {
    const std::lock_guard lock(mMutex);
    return mLastError;
}

void ServerState::setDataError(std::string error) {
    const std::lock_guard lock(mMutex);
    mDataError = std::move(error);
}

std::string ServerState::dataError() const {
    const std::lock_guard lock(mMutex);
    return mDataError;
}

std::shared_ptr<LiveCell> ServerState::liveCell() const {
    const std::lock_guard lock(mMutex);
    return mLiveCell;
}

void ServerState::setLiveCell(std::shared_ptr<LiveCell> cell) {
    std::shared_ptr<LiveCell> previous;
    {
        const std::lock_guard lock(mMutex);
        previous = std::exchange(mLiveCell, std::move(cell));
    }
    // Destroyed (its watcher joined) outside the lock: the watcher may be
    // in the middle of serving a version, which takes the lock.
}

} // namespace marion::server
