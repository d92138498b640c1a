#pragma once
// marion-server's core (paper §5.4.2): HTTP and WebSocket on one port, the
// render workers behind it, and a graceful stop. docs/protocol.md is the
// contract with clients.

#include <marion/balancer/Dispatcher.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace marion::server {

struct ServerConfig {
    std::string host = "127.0.0.1";
    std::uint16_t port = 8080;       // 0 picks a free one
    std::string gpus = "all";        // "all" or device indices "0,2"
    int workers = 0;                 // 0: one per selected device
    int ioThreads = 2;               // network threads
    std::filesystem::path manifest;  // empty: the built-in cell
    std::filesystem::path webRoot;   // the web client's files
    std::filesystem::path shaders;   // GLSL root
    std::filesystem::path cache;     // processed-data cache; empty: none
    std::filesystem::path costCache; // cost tables; empty: not kept
    int jpegQuality = 85;
    int encodeThreads = 0; // threads encoding one frame per worker; 0: 2 x cores / workers, 1..4
    int maxWidth = 4096;
    int maxHeight = 4096;
    std::int64_t maxPixels = 3840LL * 2160; // width x height of one frame (4K UHD)
    // H.264 frames: "auto" (h264_nvenc when it opens, else libx264),
    // "libx264", "h264_nvenc" or "off" (JPEG only); libx264's preset.
    std::string h264Encoder = "auto";
    std::string h264Preset = "veryfast";
    std::size_t maxMessageBytes = 64 * 1024;
    double maxRenderRate = 30.0; // renders per second per connection (burst: one second's worth)
    std::size_t maxConnections = 256;
    std::chrono::seconds idleTimeout{300};
    double tourGrace = 30.0; // seconds a keyed tour waits for its presenter to come back; 0: none
    std::chrono::seconds headerTimeout{10};         // a request's whole header, from its first wait
    std::size_t maxPendingBytes = 32 * 1024 * 1024; // unsent bytes per connection
    // Unsent bytes the kernel holds per connection (TCP_NOTSENT_LOWAT); the
    // rest waits in the server's own queue, where newer frames replace
    // stale ones. 0: the kernel's own limit (its send buffer, megabytes).
    std::size_t tcpUnsentBytes = 128 * 1024;
    std::size_t maxQueuePerWorker = 64;
    std::chrono::seconds drainTimeout{30};
    // WebSocket origins: empty: the server's own; origins, "self" or "*" (OriginPolicy.h)
    std::vector<std::string> allowedOrigins;
    std::string operatorToken; // empty: operator actions disabled
    std::string authorToken;   // empty: authoring (/api/views, /api/stories, jobs) disabled
    balancer::Policy balancer = balancer::Policy::Cost;
    int sampleViews = 2;             // cost-table sampling: viewpoints
    int sampleRepeats = 2;           // and repetitions per mask
    bool sampleCostSettings = true;  // also time the settings that change frame time
    double watchShaders = 1.0;       // seconds between checks of the shader files; 0: no hot reload
    std::filesystem::path dataScene; // data scene plugin; empty: the cell's, built in
    std::filesystem::path renderScene; // render scene plugin; empty: the cell's
    double watchScenes = 1.0;      // seconds between checks of the scene plugins; 0: no hot reload
    std::filesystem::path presets; // view presets and stories; empty: none
    double watchPresets = 1.0;     // seconds between checks of the presets folder; 0: read once
    double frameCacheMb = 256.0;   // frame cache in MiB; 0: off (no sharing either)
    // Cached frames warped to nearby cameras: "off", "busy" (when a render
    // would wait over reprojectWaitMs) or "always"; within these distances.
    std::string reproject = "busy";
    double reprojectWaitMs = 50.0;
    double reprojectMaxDeg = 2.0;
    double reprojectMaxDolly = 0.1; // |ln| of the distance ratio
    // Renders predicted to miss it are degraded, warped or refused; unset: none.
    std::optional<double> deadlineMs;
    std::filesystem::path renderJobsDir; // render jobs' videos; empty: a temporary folder
    double renderJobRetention = 3600.0;  // seconds a finished job and its video are kept
    // Seconds between checks of the manifest and the files it names; a
    // settled change is re-processed and swapped in. Unset: not watched.
    std::optional<double> watchData;

    // Throws ConfigError naming the first setting out of range.
    void validate() const;
};

class RenderServer {
public:
    explicit RenderServer(ServerConfig config);
    ~RenderServer();
    RenderServer(const RenderServer&) = delete;
    RenderServer& operator=(const RenderServer&) = delete;

    // Binds, calls `onListening` with "http://HOST:PORT", loads the data and
    // starts the workers in the background, and serves until SIGTERM or
    // SIGINT (or requestStop()). Returns the process exit code: 0 after a
    // graceful stop, 1 when the data could not be loaded or no worker could
    // start. Throws Error when the port cannot be bound.
    int run(const std::function<void(const std::string&)>& onListening);

    // Begins the graceful stop from any thread.
    void requestStop();

private:
    struct State;
    std::shared_ptr<State> mState;
};

} // namespace marion::server
