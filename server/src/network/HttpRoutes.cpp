#include "HttpRoutes.h"

#include <marion/core/FileIo.h>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <sstream>
#include <variant>

namespace marion::server {

namespace beast = boost::beast;
namespace http = boost::beast::http;
using nlohmann::json;

namespace {

// Static files above this are not served from memory.
constexpr std::uintmax_t MAX_STATIC_FILE_BYTES = 64u * 1024u * 1024u;

HttpResponse response(const HttpRequest& request, http::status status, std::string body,
                      const char* type) {
    HttpResponse res{status, request.version()};
    res.set(http::field::server, "marion");
    res.set(http::field::content_type, type);
    res.set(http::field::cache_control, "no-store");
    res.keep_alive(request.keep_alive());
    if (request.method() == http::verb::head) {
        res.content_length(body.size());
    } else {
        res.body() = std::move(body);
        res.prepare_payload();
    }
    return res;
}

HttpResponse jsonResponse(const HttpRequest& request, const json& body,
                          http::status status = http::status::ok) {
    return response(request, status,
                    body.dump(-1, ' ', false, json::error_handler_t::replace) + "\n",
                    "application/json");
}

std::string_view pathOf(std::string_view target) {
    return target.substr(0, target.find_first_of("?#"));
}

// The raw value of the query parameter `name` of `target`; nullopt when absent.
std::optional<std::string_view> queryParameter(std::string_view target, std::string_view name) {
    const std::size_t question = target.find('?');
    if (question == std::string_view::npos) {
        return std::nullopt;
    }
    std::string_view query = target.substr(question + 1);
    query = query.substr(0, query.find('#'));
    while (!query.empty()) {
        const std::string_view pair = query.substr(0, query.find('&'));
        query.remove_prefix(std::min(query.size(), pair.size() + 1));
        if (pair.substr(0, pair.find('=')) == name) {
            const std::size_t equals = pair.find('=');
            return equals == std::string_view::npos ? std::string_view() : pair.substr(equals + 1);
        }
    }
    return std::nullopt;
}

// GET /api/origin?origin=O: whether a page of origin O (else the request's
// Origin) may open a WebSocket here, and why not. A browser shows a page no
// reason for a refused upgrade, so the web client asks this after a first
// connection that failed; any page may read the answer (CORS), which grants
// nothing and holds only what the request itself said and the verdict.
HttpResponse originAnswer(const ServerState& state, const HttpRequest& request) {
    std::optional<std::string> origin;
    if (const auto given = queryParameter(toStd(request.target()), "origin")) {
        origin = percentDecode(*given);
        if (!origin) {
            return textResponse(request, http::status::bad_request,
                                "the origin parameter has a malformed percent-escape\n");
        }
    } else if (const auto header = originOf(request)) {
        origin = std::string(*header);
    }
    const RequestAddress address = requestAddress(request);
    const OriginPolicy::Verdict verdict = state.origins.check(
        origin ? std::optional<std::string_view>(*origin) : std::nullopt, address);
    const std::optional<Origin> own = requestOrigin(address);
    HttpResponse res =
        jsonResponse(request, {{"origin", origin ? json(*origin) : json(nullptr)},
                               {"allowed", verdict.allowed},
                               {"reason", verdict.allowed ? json(nullptr) : json(verdict.reason)},
                               {"own_origin", own ? json(own->toString()) : json(nullptr)},
                               {"policy", std::string(toString(state.origins.kind()))}});
    res.set(http::field::access_control_allow_origin, "*");
    return res;
}

// Whether the request's Authorization header is "Bearer `token`", compared
// in constant time so that the token cannot be guessed by timing.
bool bearerMatches(const HttpRequest& request, const std::string& token) {
    const auto header = request.find(http::field::authorization);
    const std::string expected = "Bearer " + token;
    const std::string_view given =
        header == request.end() ? std::string_view() : toStd(header->value());
    unsigned char difference = 0;
    for (std::size_t i = 0; i < expected.size(); ++i) {
        difference |= static_cast<unsigned char>((i < given.size() ? given[i] : 0) ^ expected[i]);
    }
    return given.size() == expected.size() && difference == 0;
}

// Operator actions: 403 when no token is configured, 401 for a wrong one.
std::optional<HttpResponse> refuseOperator(const ServerState& state, const HttpRequest& request) {
    if (state.config.operatorToken.empty()) {
        return textResponse(request, http::status::forbidden,
                            "operator actions are disabled: no operator token is set "
                            "(MARION_OPERATOR_TOKEN or --operator-token-file)\n");
    }
    const auto header = request.find(http::field::authorization);
    if (!bearerMatches(request, state.config.operatorToken)) {
        HttpResponse res =
            textResponse(request, http::status::unauthorized,
                         header == request.end() ? "operator actions need an Authorization: "
                                                   "Bearer header\n"
                                                 : "the operator token is wrong\n");
        res.set(http::field::www_authenticate, "Bearer");
        return res;
    }
    return std::nullopt;
}

HttpResponse authoringError(const HttpRequest& request, http::status status, std::string_view code,
                            const std::string& message) {
    return jsonResponse(request, {{"error", code}, {"message", message}}, status);
}

// Authoring (docs/stories.md): 403 with the reason when it is off (no
// author token), the request has no bearer token or the wrong one.
std::optional<HttpResponse> refuseAuthor(const ServerState& state, const HttpRequest& request) {
    if (state.config.authorToken.empty()) {
        return authoringError(request, http::status::forbidden, "authoring_off",
                              "authoring is off: no author token is set (MARION_AUTHOR_TOKEN or "
                              "--author-token-file; docs/operations.md)");
    }
    if (request.find(http::field::authorization) == request.end()) {
        return authoringError(request, http::status::forbidden, "no_token",
                              "authoring needs an Authorization: Bearer header with the author "
                              "token");
    }
    if (!bearerMatches(request, state.config.authorToken)) {
        return authoringError(request, http::status::forbidden, "wrong_token",
                              "the author token is wrong");
    }
    return std::nullopt;
}

std::optional<std::string> headerOf(const HttpRequest& request, http::field field) {
    const auto header = request.find(field);
    if (header == request.end()) {
        return std::nullopt;
    }
    return std::string(toStd(header->value()));
}

// /api/views[/NAME] and /api/stories[/NAME]: `rest` is what follows the
// collection's path ("" for the list, "/NAME" for one).
HttpResponse authoringAnswer(ServerState& state, const HttpRequest& request, AuthoredKind kind,
                             std::string_view rest) {
    const http::verb method = request.method();
    const bool get = method == http::verb::get || method == http::verb::head;
    const bool one = !rest.empty();
    if (!(get || (one && (method == http::verb::put || method == http::verb::delete_)))) {
        HttpResponse res = authoringError(
            request, http::status::method_not_allowed, "method_not_allowed",
            one ? "this path takes GET, HEAD, PUT or DELETE" : "this path takes GET or HEAD");
        res.set(http::field::allow, one ? "GET, HEAD, PUT, DELETE" : "GET, HEAD");
        return res;
    }
    if (auto refusal = refuseAuthor(state, request)) {
        return std::move(*refusal);
    }
    if (!state.authoring) {
        return authoringError(request, http::status::conflict, "no_presets_folder",
                              "this server has no presets folder to author in: start it with "
                              "--presets DIR");
    }
    const auto dataset = state.dataset();
    if (!dataset) {
        return authoringError(request, http::status::service_unavailable, "not_ready",
                              "the dataset is still loading; its schema checks what is written");
    }
    EditAnswer answer;
    if (!one) {
        answer = state.authoring->list(kind, dataset->schema);
    } else {
        const std::optional<std::string> name = percentDecode(rest.substr(1));
        if (!name) {
            return authoringError(request, http::status::bad_request, "bad_name",
                                  "the name has a malformed percent-escape");
        }
        const EditConditions conditions{headerOf(request, http::field::if_match),
                                        headerOf(request, http::field::if_none_match)};
        if (get) {
            answer = state.authoring->get(kind, *name, dataset->schema);
        } else if (method == http::verb::put) {
            answer = state.authoring->put(kind, *name, request.body(), conditions, dataset->schema);
        } else {
            answer = state.authoring->remove(kind, *name, conditions, dataset->schema);
        }
    }
    if (answer.changed && state.reloadViews) {
        state.reloadViews(); // clients see the change before the answer
    }
    HttpResponse res = response(request, static_cast<http::status>(answer.status),
                                std::move(answer.body), "application/json");
    if (answer.status == 204) {
        res.body().clear();
        res.content_length(0);
    }
    if (!answer.etag.empty()) {
        res.set(http::field::etag, answer.etag);
    }
    return res;
}

HttpResponse jobResponse(const HttpRequest& request, JobAnswer answer) {
    HttpResponse res = response(request, static_cast<http::status>(answer.status),
                                std::move(answer.body), "application/json");
    if (answer.status == 204) {
        res.body().clear();
        res.content_length(0);
    }
    return res;
}

// A file's name as a download's (RFC 6266's UTF-8 form, percent-encoded).
std::string downloadName(const std::filesystem::path& path) {
    std::string encoded;
    for (const char byte : path.filename().string()) {
        const auto c = static_cast<unsigned char>(byte);
        if (std::isalnum(c) != 0 || c == '.' || c == '-' || c == '_') {
            encoded += static_cast<char>(c);
        } else {
            char hex[4];
            std::snprintf(hex, sizeof hex, "%%%02X", c);
            encoded += hex;
        }
    }
    return encoded;
}

// /api/render-jobs[/ID[/video]]: `rest` is what follows the collection's path.
HttpAnswer renderJobsAnswer(ServerState& state, const HttpRequest& request, std::string_view rest) {
    const http::verb method = request.method();
    const bool get = method == http::verb::get || method == http::verb::head;
    std::string_view id = rest.empty() ? rest : rest.substr(1);
    const bool video = id.ends_with("/video");
    if (video) {
        id.remove_suffix(6);
    }
    const char* allowed = id.empty() ? "GET, HEAD, POST"
                          : video    ? "GET, HEAD"
                                     : "GET, HEAD, DELETE";
    const bool ok = id.empty() ? get || method == http::verb::post
                               : get || (!video && method == http::verb::delete_);
    if (!ok || id.find('/') != std::string_view::npos) {
        HttpResponse res =
            authoringError(request, ok ? http::status::not_found : http::status::method_not_allowed,
                           ok ? "not_found" : "method_not_allowed",
                           ok ? "no such path" : std::string("this path takes ") + allowed);
        if (!ok) {
            res.set(http::field::allow, allowed);
        }
        return res;
    }
    if (auto refusal = refuseAuthor(state, request)) {
        return std::move(*refusal);
    }
    RenderJobs& jobs = *state.renderJobs;
    if (id.empty()) {
        return jobResponse(request, get ? jobs.list() : jobs.submit(request.body()));
    }
    if (!video) {
        return jobResponse(request, get ? jobs.status(id) : jobs.cancel(id));
    }
    auto file = jobs.video(id);
    if (auto* refused = std::get_if<JobAnswer>(&file)) {
        return jobResponse(request, std::move(*refused));
    }
    // Streamed from the file, opened now: the retention may delete the
    // video while it is sent, which the open file outlives.
    const std::filesystem::path& path = std::get<std::filesystem::path>(file);
    http::file_body::value_type body;
    beast::error_code error;
    body.open(path.c_str(), beast::file_mode::scan, error);
    if (error) {
        return authoringError(request, http::status::internal_server_error, "video_unreadable",
                              "the video " + path.filename().string() +
                                  " cannot be served: " + error.message());
    }
    const std::string disposition = "attachment; filename*=UTF-8''" + downloadName(path);
    if (method == http::verb::head) {
        // The headers alone: a file body is always written whole.
        HttpResponse res = response(request, http::status::ok, {}, "video/mp4");
        res.content_length(body.size());
        res.set(http::field::content_disposition, disposition);
        return res;
    }
    FileResponse res{http::status::ok, request.version()};
    res.set(http::field::server, "marion");
    res.set(http::field::content_type, "video/mp4");
    res.set(http::field::cache_control, "no-store");
    res.set(http::field::content_disposition, disposition);
    res.keep_alive(request.keep_alive());
    res.body() = std::move(body);
    res.prepare_payload();
    return res;
}

json cacheStatus(const std::shared_ptr<RenderService>& service) {
    if (!service || !service->cacheEnabled()) {
        return nullptr;
    }
    const FrameCacheStats s = service->cacheStats();
    return {{"capacity_bytes", s.capacityBytes},
            {"bytes", s.bytes},
            {"entries", s.entries},
            {"in_flight", s.inFlight},
            {"hits", s.hits},
            {"shared", s.shared},
            {"misses", s.misses},
            {"evictions", s.evictions},
            {"generation", s.generation}};
}

json viewsStatus(const ServerState& state) {
    const std::shared_ptr<const ViewLibrary> library = state.views();
    if (!library) {
        return nullptr;
    }
    json errors = json::array();
    for (const ViewLibrary::FileError& error : library->errors()) {
        errors.push_back({{"file", error.file}, {"error", error.error}});
    }
    return {{"folder", state.config.presets.string()},
            {"view_presets", library->viewCount()},
            {"stories", library->storyCount()},
            {"reloads", state.viewReloads.load()},
            {"errors", errors}};
}

// The dataset serving, why the last update was refused, and the data
// watcher's figures (null without --watch-data).
json datasetStatus(const ServerState& state) {
    const auto dataset = state.dataset();
    if (!dataset) {
        return nullptr;
    }
    const std::string error = state.dataError();
    json watch = nullptr;
    if (const auto live = state.liveCell()) {
        watch = {{"manifest", state.config.manifest.string()},
                 {"seconds", state.config.watchData.value_or(0.0)},
                 {"updates", live->updates()},
                 {"failures", live->failures()},
                 {"process_ms", live->lastProcessMs()}};
    }
    return {{"name", dataset->name},
            {"version", dataset->version},
            {"error", error.empty() ? json(nullptr) : json(error)},
            {"watch", std::move(watch)}};
}

json orNull(const std::string& text) {
    return text.empty() ? json(nullptr) : json(text);
}

// The EGL devices as listed at start-up (no display is opened for that),
// with the vendor a worker's context found on each: null on a device no
// worker opened (yet).
json devicesStatus(const ServerState& state, const json& workers) {
    json devices = json::parse(state.devicesJson);
    for (json& device : devices) {
        device["egl_vendor"] = nullptr;
        for (const json& worker : workers) {
            if (worker["device_index"] == device["index"] && !worker["egl_vendor"].is_null()) {
                device["egl_vendor"] = worker["egl_vendor"];
                break;
            }
        }
    }
    return devices;
}

json statusJson(const ServerState& state) {
    const TourStats tours = state.tours.stats();
    const auto service = state.service();
    json workers = json::array();
    std::string shaderError; // the first worker's, when a shader reload failed
    if (service) {
        for (const WorkerStatus& worker : service->status()) {
            workers.push_back(
                {{"worker", worker.worker},
                 {"device_index", worker.deviceIndex},
                 {"device", worker.device},
                 {"egl_vendor", orNull(worker.eglVendor)},
                 {"driver", orNull(worker.driver)},
                 {"ready", worker.ready},
                 {"error", worker.error.empty() ? json(nullptr) : json(worker.error)},
                 {"load", worker.load},
                 {"frames", worker.frames},
                 {"errors", worker.errors},
                 {"warmup_ms", worker.warmupMs},
                 {"encode_threads", worker.encodeThreads},
                 {"shader_error",
                  worker.shaderError.empty() ? json(nullptr) : json(worker.shaderError)},
                 {"shader_reloads", worker.shaderReloads},
                 {"scene_error",
                  worker.sceneError.empty() ? json(nullptr) : json(worker.sceneError)},
                 {"scene_reloads", worker.sceneReloads},
                 {"rebuilds", worker.rebuilds},
                 {"reset_notification", worker.resetNotification}});
            if (shaderError.empty()) {
                shaderError = worker.shaderError;
            }
        }
    }
    json devices = devicesStatus(state, workers); // before `workers` is moved below
    const std::string lastError = state.lastError();
    const LoadedScenes loaded = state.scenes();
    const auto sceneStatus = [](const LoadedScenes::Slot& slot) -> json {
        if (!slot.plugin) {
            return nullptr;
        }
        return {{"file", slot.plugin->file().string()},
                {"name", slot.plugin->name()},
                {"build", slot.plugin->contentHash()},
                {"reloads", slot.reloads},
                {"load_ms", slot.loadMs},
                {"swap_ms", slot.swapMs},
                // Why the last new build was refused (the one above serves on).
                {"error", slot.error.empty() ? json(nullptr) : json(slot.error)}};
    };
    return {
        {"protocol", PROTOCOL_VERSION},
        {"dataset", datasetStatus(state)},
        // The schema and shaders the frames are rendered with, hashed.
        {"scene", service ? json{{"version", service->sceneVersion()}} : json(nullptr)},
        {"scenes", {{"data", sceneStatus(loaded.data)}, {"render", sceneStatus(loaded.render)}}},
        {"ready", state.notReadyReason().empty()},
        {"draining", state.draining.load()},
        {"reloading", state.reloading.load() || state.dataUpdating.load()},
        {"connections", state.sessionCount()},
        {"frame_cache", cacheStatus(service)},
        // H.264 frames: the encoder "auto" found (or the one named), or off.
        {"h264", state.h264 ? json{{"encoder", state.h264->encoder == "auto"
                                                   ? H264Encoder::available().front()
                                                   : state.h264->encoder},
                                   {"preset", state.h264->preset}}
                            : json(nullptr)},
        {"views", viewsStatus(state)},
        {"tours",
         {{"tours", tours.tours}, {"viewers", tours.viewers}, {"frames", tours.framesPresented}}},
        {"workers", std::move(workers)},
        {"devices", std::move(devices)},
        {"last_error", lastError.empty() ? json(nullptr) : json(lastError)},
        // Why the last shader reload failed (the old programs serve on).
        {"shader_error", shaderError.empty() ? json(nullptr) : json(shaderError)}};
}

HttpResponse staticFile(ServerState& state, const HttpRequest& request) {
    const StaticFile file = state.staticFiles.resolve(toStd(request.target()));
    if (file.status != 200) {
        return textResponse(request, static_cast<http::status>(file.status), file.reason + "\n");
    }
    std::error_code error;
    const std::uintmax_t size = std::filesystem::file_size(file.path, error);
    if (error || size > MAX_STATIC_FILE_BYTES) {
        return textResponse(request, http::status::not_found, "no such file\n");
    }
    std::ifstream in(file.path, std::ios::binary);
    std::string body(static_cast<std::size_t>(size), '\0');
    if (!in.read(body.data(), static_cast<std::streamsize>(size))) {
        return textResponse(request, http::status::internal_server_error,
                            "the file could not be read\n");
    }
    HttpResponse res = response(request, http::status::ok, std::move(body), file.mimeType.c_str());
    res.set(http::field::cache_control, "no-cache");
    res.set("X-Content-Type-Options", "nosniff");
    return res;
}

} // namespace

RequestAddress requestAddress(const HttpRequest& request) {
    const auto field = [&request](std::string_view name) {
        const auto header = request.find(boost::beast::string_view(name.data(), name.size()));
        return header == request.end() ? std::string_view() : toStd(header->value());
    };
    return {field("Host"), field("X-Forwarded-Host"), field("X-Forwarded-Proto"),
            field("X-Forwarded-Port")};
}

std::optional<std::string_view> originOf(const HttpRequest& request) {
    const auto header = request.find(http::field::origin);
    if (header == request.end()) {
        return std::nullopt;
    }
    return toStd(header->value());
}

HttpResponse textResponse(const HttpRequest& request, http::status status, std::string body) {
    return response(request, status, std::move(body), "text/plain; charset=utf-8");
}

HttpAnswer handleHttp(ServerState& state, const HttpRequest& request) {
    try {
        const std::string_view path = pathOf(toStd(request.target()));
        const http::verb method = request.method();
        const bool get = method == http::verb::get || method == http::verb::head;
        if (path == "/api/drain" || path == "/api/reload") {
            if (method != http::verb::post) {
                HttpResponse res = textResponse(request, http::status::method_not_allowed,
                                                std::string(path) + " takes POST\n");
                res.set(http::field::allow, "POST");
                return res;
            }
            if (auto refusal = refuseOperator(state, request)) {
                return std::move(*refusal);
            }
            if (path == "/api/drain") {
                spdlog::info("operator: drain");
                state.drain();
                return jsonResponse(request, {{"draining", true}});
            }
            const ReloadResult reload = state.reload();
            if (!reload.ok()) {
                return jsonResponse(request, {{"reloading", false}, {"error", reload.why()}},
                                    http::status::conflict);
            }
            spdlog::info("operator: reload");
            return jsonResponse(request, {{"reloading", true}}, http::status::accepted);
        }
        for (const auto& [prefix, kind] :
             {std::pair{std::string_view("/api/views"), AuthoredKind::ViewPreset},
              std::pair{std::string_view("/api/stories"), AuthoredKind::Story}}) {
            if (path.starts_with(prefix) &&
                (path.size() == prefix.size() || path[prefix.size()] == '/')) {
                return authoringAnswer(state, request, kind, path.substr(prefix.size()));
            }
        }
        if (constexpr std::string_view jobs = "/api/render-jobs";
            state.renderJobs && path.starts_with(jobs) &&
            (path.size() == jobs.size() || path[jobs.size()] == '/')) {
            return renderJobsAnswer(state, request, path.substr(jobs.size()));
        }
        if (!get) {
            HttpResponse res = textResponse(request, http::status::method_not_allowed,
                                            "this path takes GET or HEAD\n");
            res.set(http::field::allow, "GET, HEAD");
            return res;
        }
        if (path == "/healthz") {
            return textResponse(request, http::status::ok, "ok\n");
        }
        if (path == "/readyz") {
            const std::string reason = state.notReadyReason();
            return reason.empty()
                       ? textResponse(request, http::status::ok, "ready\n")
                       : textResponse(request, http::status::service_unavailable, reason + "\n");
        }
        if (path == "/metrics") {
            std::vector<WorkerSample> workers;
            FrameCacheStats cache;
            if (const auto service = state.service()) {
                for (const WorkerStatus& worker : service->status()) {
                    workers.push_back({worker.worker, worker.frames, worker.load, worker.rebuilds});
                }
                cache = service->cacheStats();
            }
            return response(request, http::status::ok,
                            state.metrics.prometheusText(workers, cache, state.tours.stats()),
                            "text/plain; version=0.0.4; charset=utf-8");
        }
        if (path == "/api/schema") {
            const auto dataset = state.dataset();
            return response(request, http::status::ok,
                            (dataset ? dataset->schemaJson : std::string("{}")) + "\n",
                            "application/json");
        }
        if (path == "/api/origin") {
            return originAnswer(state, request);
        }
        if (path == "/api/status") {
            return jsonResponse(request, statusJson(state));
        }
        if (path == "/api/costs") {
            if (const auto service = state.service()) {
                return response(request, http::status::ok, service->costsJson() + "\n",
                                "application/json");
            }
            return jsonResponse(request, {{"policy", balancer::policyName(state.config.balancer)},
                                          {"ready", false},
                                          {"workers", json::array()}});
        }
        if (path == "/ws") {
            return textResponse(request, http::status::bad_request,
                                "/ws is the WebSocket endpoint: send an Upgrade request\n");
        }
        return staticFile(state, request);
    } catch (const std::exception& error) {
        spdlog::error("HTTP {} failed: {}", std::string(request.target()), error.what());
        return textResponse(request, http::status::internal_server_error,
                            std::string("internal error: ") + error.what() + "\n");
    }
}

} // namespace marion::server
