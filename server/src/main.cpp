// marion-server: the remote-rendering server (paper §5.4.2). HTTP and
// WebSocket on one port (docs/protocol.md), a render worker per EGL context.

#include <marion/core/Error.h>
#include <marion/core/FaultInjection.h>
#include <marion/core/FileIo.h>
#include <marion/core/Logging.h>
#include <marion/data/ProcessedCache.h>
#include <marion/gl/Device.h>
#include <marion/scene/ScenePlugin.h>
#include <marion/server/RenderServer.h>

#include <boost/program_options.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <sys/resource.h>

namespace po = boost::program_options;

namespace {

std::vector<std::string> splitList(const std::string& text) {
    std::vector<std::string> items;
    std::stringstream stream(text);
    std::string item;
    while (std::getline(stream, item, ',')) {
        if (!item.empty()) {
            items.push_back(item);
        }
    }
    return items;
}

// Every connection is a descriptor: the soft limit (often 1024) is raised to
// the hard one, and a hard limit too low for --max-connections is said.
void raiseDescriptorLimit(std::size_t maxConnections) {
    rlimit limit{};
    if (getrlimit(RLIMIT_NOFILE, &limit) != 0) {
        return;
    }
    if (limit.rlim_cur < limit.rlim_max) {
        rlimit raised = limit;
        raised.rlim_cur = limit.rlim_max;
        if (setrlimit(RLIMIT_NOFILE, &raised) == 0) {
            limit = raised;
        }
    }
    // Files, the GL driver and the listener need some beside the sockets.
    constexpr rlim_t SPARE = 64;
    if (limit.rlim_cur != RLIM_INFINITY && limit.rlim_cur < maxConnections + SPARE) {
        spdlog::warn("open files are limited to {}, fewer than --max-connections {} needs (about "
                     "{}); connections above it will be refused (raise the limit: ulimit -n, or "
                     "the container's nofile limit)",
                     limit.rlim_cur, maxConnections, maxConnections + SPARE);
    }
}

// A bearer token (the operator's, the author's): from its --*-token-file
// (one line; trailing white space, such as the newline of `echo` or an
// editor, is dropped) or from its environment variable, never both (which
// one would serve is a surprise waiting to happen when one is rotated).
// Empty: what it guards is off. Errors name the file, never its contents.
std::string bearerToken(const char* variableName, const std::string& flag, const std::string& what,
                        const std::string& file) {
    const char* variable = std::getenv(variableName);
    const bool fromEnvironment = variable != nullptr && *variable != '\0';
    if (file.empty()) {
        return fromEnvironment ? std::string(variable) : std::string();
    }
    if (fromEnvironment) {
        throw marion::ConfigError("the " + what + " token is given twice: " + variableName +
                                  " is set and " + flag + " " + file + " is given; unset one");
    }
    constexpr std::uintmax_t MAX_TOKEN_BYTES = 4096;
    std::error_code error;
    const std::uintmax_t size = std::filesystem::file_size(file, error);
    if (error) {
        throw marion::ConfigError(flag + " " + file + ": cannot read it: " + error.message());
    }
    if (size > MAX_TOKEN_BYTES) {
        throw marion::ConfigError(flag + " " + file + ": " + std::to_string(size) +
                                  " bytes, not a token (at most " +
                                  std::to_string(MAX_TOKEN_BYTES) + ")");
    }
    std::string token = marion::readFileText(file); // IoError names the file and why
    while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back())) != 0) {
        token.pop_back();
    }
    if (token.empty()) {
        throw marion::ConfigError(flag + " " + file +
                                  " is empty: write the token into it (openssl rand -hex 32)");
    }
    // It goes into an Authorization header: one word of visible ASCII.
    if (!std::all_of(token.begin(), token.end(),
                     [](unsigned char c) { return c > 32 && c < 127; })) {
        throw marion::ConfigError(flag + " " + file +
                                  ": the token must be one line of visible ASCII characters "
                                  "without spaces");
    }
    return token;
}

// --port-file: the port listened on (--port 0 picks one), for a container
// health check that must follow --port and MARION_PORT. Emptied before
// anything starts (a file left by an earlier run names a port nobody may
// listen on, and a folder that cannot be written is said at once), written
// whole once the port is bound, removed at exit.
class PortFile {
public:
    explicit PortFile(std::filesystem::path path)
        : mPath(std::move(path)) {
        if (!mPath.empty()) {
            try {
                marion::writeFileAtomically(mPath, {});
            } catch (const marion::Error& error) {
                throw marion::ConfigError(std::string("--port-file: ") + error.what());
            }
        }
    }
    ~PortFile() {
        if (!mPath.empty()) {
            std::error_code ignored;
            std::filesystem::remove(mPath, ignored);
        }
    }
    PortFile(const PortFile&) = delete;
    PortFile& operator=(const PortFile&) = delete;

    // `url` is RenderServer's "http://HOST:PORT". A failure is logged: the
    // server serves on, only the health check that reads the file fails.
    void write(const std::string& url) const {
        if (mPath.empty()) {
            return;
        }
        const std::string text = url.substr(url.rfind(':') + 1) + "\n";
        try {
            marion::writeFileAtomically(
                mPath, {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
        } catch (const marion::Error& error) {
            spdlog::error("--port-file: {}", error.what());
        }
    }

private:
    std::filesystem::path mPath;
};

} // namespace

int main(int argc, char** argv) {
    marion::server::ServerConfig config;
    std::string logLevel;
    std::string manifest;
    std::string dataScene;
    std::string presets;
    std::string renderJobsDir;
    std::string renderScene;
    std::string webRoot =
        marion::shippedFolder("MARION_WEB_ROOT", "share/marion/web-client", MARION_DEFAULT_WEB_ROOT)
            .string();
    std::string shaderDir;
    std::string cacheDir;
    std::string costCacheDir;
    std::string origins;
    std::string portFile;
    // MARION_HOST, MARION_PORT and MARION_PORT_FILE set the defaults (a
    // container's entry point); --host, --port and --port-file still win.
    if (const char* file = std::getenv("MARION_PORT_FILE"); file != nullptr && *file != '\0') {
        portFile = file;
    }
    if (const char* host = std::getenv("MARION_HOST"); host != nullptr && *host != '\0') {
        config.host = host;
    }
    int port = config.port;
    if (const char* text = std::getenv("MARION_PORT"); text != nullptr && *text != '\0') {
        char* end = nullptr;
        const long value = std::strtol(text, &end, 10);
        if (*end != '\0' || value < 0 || value > 65535) {
            std::cerr << "marion-server: MARION_PORT must be a port number 0..65535, not \"" << text
                      << "\"\n";
            return 2;
        }
        port = static_cast<int>(value);
    }
    long idleSeconds = config.idleTimeout.count();
    long headerSeconds = config.headerTimeout.count();
    std::string tokenFile;
    std::string authorTokenFile;
    long drainSeconds = config.drainTimeout.count();
    double watchData = 0.0;
    std::string balancerName = "cost";
    std::string costSettings = "on";
    double deadline = 0.0;
    po::options_description description(
        "marion-server: remote rendering of illustrated cells over WebSocket\n\n"
        "  marion-server                               the built-in cell on 127.0.0.1:8080\n"
        "  marion-server --manifest cell.json --host 0.0.0.0 --gpus all\n\n"
        "Operator actions (POST /api/drain, /api/reload) need a token: MARION_OPERATOR_TOKEN\n"
        "or --operator-token-file. Authoring (/api/views, /api/stories, /api/render-jobs)\n"
        "needs one of its own: MARION_AUTHOR_TOKEN or --author-token-file.\n\n"
        "Options");
    // clang-format off
    description.add_options()
        ("help,h", "show this help and exit")
        ("list-devices", "print the rendering devices, one per line, and exit")
        ("host", po::value(&config.host)->default_value(config.host), "address to listen on")
        ("port", po::value(&port)->default_value(port), "port; 0 picks a free one")
        ("port-file", po::value(&portFile), "write the port listened on to this file once it is bound, remove it at exit (default: MARION_PORT_FILE; the container's health check reads it)")
        ("gpus", po::value(&config.gpus)->default_value(config.gpus), "devices: all, or indices such as 0,2 (see --list-devices)")
        ("workers", po::value(&config.workers)->default_value(config.workers), "render workers (one EGL context each), spread round-robin over the devices; 0: one per device")
        ("io-threads", po::value(&config.ioThreads)->default_value(config.ioThreads), "network threads")
        ("manifest", po::value(&manifest), "the cell's manifest (docs/manifest.md); default: the built-in cell")
        ("web-root", po::value(&webRoot)->default_value(webRoot), "folder of the web client's files served at /")
        ("shader-dir", po::value(&shaderDir), "GLSL folder (default: MARION_SHADER_DIR or the built-in path)")
        ("cache-dir", po::value(&cacheDir), "processed-data cache folder (default: MARION_CACHE_DIR or ~/.cache/marion)")
        ("no-cache", "process the data without the cache (and keep no cost table)")
        ("cost-cache-dir", po::value(&costCacheDir), "where cost tables persist (default: costs/ in the cache folder)")
        ("jpeg-quality", po::value(&config.jpegQuality)->default_value(config.jpegQuality), "JPEG quality when a request names none, 1..100")
        ("encode-threads", po::value(&config.encodeThreads)->default_value(config.encodeThreads), "threads each worker encodes one frame with, in strips joined by restart markers; 0: twice the machine's cores shared among the workers, 1..4")
        ("max-width", po::value(&config.maxWidth)->default_value(config.maxWidth), "largest frame width a client may ask for")
        ("max-height", po::value(&config.maxHeight)->default_value(config.maxHeight), "largest frame height a client may ask for")
        ("max-pixels", po::value(&config.maxPixels)->default_value(config.maxPixels), "largest width x height of one frame a client may ask for (the welcome's limits.max_pixels)")
        ("h264-encoder", po::value(&config.h264Encoder)->default_value(config.h264Encoder), "H.264 frames for clients that ask for them: auto (h264_nvenc when an NVIDIA encoder opens here, else libx264), libx264, h264_nvenc, or off (JPEG only)")
        ("h264-preset", po::value(&config.h264Preset)->default_value(config.h264Preset), "libx264's speed preset (ultrafast .. medium): slower presets spend encode time for fewer bytes (bench/README.md, \"H.264 beside JPEG\")")
        ("max-message-bytes", po::value(&config.maxMessageBytes)->default_value(config.maxMessageBytes), "largest client message; larger ones close the connection with 1009")
        ("max-render-rate", po::value(&config.maxRenderRate)->default_value(config.maxRenderRate), "renders per second per connection")
        ("max-connections", po::value(&config.maxConnections)->default_value(config.maxConnections), "open WebSockets at most; more are closed with 1013")
        ("idle-timeout", po::value(&idleSeconds)->default_value(idleSeconds), "seconds without a client message before its connection is closed")
        ("tour-grace", po::value(&config.tourGrace)->default_value(config.tourGrace), "seconds a tour started with a key waits for its presenter's connection to come back before it ends; 0: it ends at once")
        ("header-timeout", po::value(&headerSeconds)->default_value(headerSeconds), "seconds a connection has for a whole request header, however it trickles in (from its opening or the previous answer); then it is closed")
        ("max-pending-bytes", po::value(&config.maxPendingBytes)->default_value(config.maxPendingBytes), "unsent bytes per connection before it is closed with 1008 (a client that does not read)")
        ("tcp-unsent-bytes", po::value(&config.tcpUnsentBytes)->default_value(config.tcpUnsentBytes), "unsent bytes the kernel holds per connection (TCP_NOTSENT_LOWAT); more wait in the server's queue, where a slow tour viewer skips frames; 0: the kernel's default (megabytes of stale frames on a slow link)")
        ("max-queue", po::value(&config.maxQueuePerWorker)->default_value(config.maxQueuePerWorker), "renders queued or in flight per worker before 'overloaded'")
        ("drain-timeout", po::value(&drainSeconds)->default_value(drainSeconds), "seconds a graceful stop waits for queued renders")
        ("allowed-origins", po::value(&origins), "comma-separated origins whose pages may open a WebSocket, such as https://cells.example.org; self: the server's own (the page it serves, from Host or X-Forwarded-Host/-Proto/-Port); *: any. Default: self. Clients that send no Origin (not browsers) are let in")
        ("operator-token-file", po::value(&tokenFile), "file holding the operator token (trailing white space dropped), instead of MARION_OPERATOR_TOKEN; giving both is an error")
        ("author-token-file", po::value(&authorTokenFile), "file holding the author token that lets illustrators save view presets and stories (--presets), instead of MARION_AUTHOR_TOKEN; giving both is an error")
        ("balancer", po::value(&balancerName)->default_value(balancerName), "dispatch policy: cost (start-up timed cost table), least-queue or round-robin")
        ("sample-views", po::value(&config.sampleViews)->default_value(config.sampleViews), "cost table: viewpoints timed per visibility mask")
        ("sample-repeats", po::value(&config.sampleRepeats)->default_value(config.sampleRepeats), "cost table: repetitions per viewpoint")
        ("cost-settings", po::value(&costSettings)->default_value(costSettings), "cost table: on also times the settings that change frame time (effects, blur radii, volume steps) so estimates follow them; off times visibility and size only")
        ("data-scene", po::value(&dataScene), ("data scene plugin (loading and processing); default: " + marion::ScenePlugin::defaultDataScene().string() + " ($MARION_SCENE_DIR names another folder)").c_str())
        ("render-scene", po::value(&renderScene), ("render scene plugin (parameters, rendering, compositing); default: " + marion::ScenePlugin::defaultRenderScene().string()).c_str())
        ("watch-scenes", po::value(&config.watchScenes)->default_value(config.watchScenes), "seconds between checks of the scene plugin files; a new build is loaded from a private copy and swapped in on every worker between frames, one that fails leaves the old serving (see /api/status); 0: no hot reload")
        ("watch-shaders", po::value(&config.watchShaders)->default_value(config.watchShaders), "seconds between checks of the shader files; a change recompiles every program between frames, a program that does not build leaves the old ones serving (see /api/status); 0: no hot reload")
        ("presets", po::value(&presets), "folder of view presets and stories (docs/stories.md), listed in the welcome and rendered by name; hot-reloaded")
        ("watch-presets", po::value(&config.watchPresets)->default_value(config.watchPresets), "seconds between checks of the presets folder; 0: read once")
        ("render-jobs-dir", po::value(&renderJobsDir), "folder for the videos of render jobs (POST /api/render-jobs), emptied at start; default a temporary folder of this process")
        ("render-job-retention", po::value(&config.renderJobRetention)->default_value(config.renderJobRetention), "seconds a finished render job and its video are kept")
        ("frame-cache-mb", po::value(&config.frameCacheMb)->default_value(config.frameCacheMb), "frame cache in MiB: an exact repeat of a render state is answered without rendering, and renders of one state in flight are shared; 0: off")
        ("reproject", po::value(&config.reproject)->default_value(config.reproject), "answer a render first with a cached frame of the same state from a nearby camera, warped to its camera on a worker's GPU, the exact frame following unless a newer render replaces it: off; busy, when the cost table says the render would wait longer than --reproject-wait-ms; always. Needs the frame cache")
        ("reproject-wait-ms", po::value(&config.reprojectWaitMs)->default_value(config.reprojectWaitMs), "--reproject busy: the predicted wait in ms before a render that warrants a warp")
        ("reproject-max-deg", po::value(&config.reprojectMaxDeg)->default_value(config.reprojectMaxDeg), "how far in degrees a cached frame's camera may be from the one asked for to be warped to it")
        ("reproject-max-dolly", po::value(&config.reprojectMaxDolly)->default_value(config.reprojectMaxDolly), "and how far in distance to the target, as |ln| of the ratio (0.1: about 10 %)")
        ("deadline-ms", po::value(&deadline), "a render the cost table predicts would take longer (queue wait plus its estimate) is rendered at the best quality preset that fits, warped from a cached frame when even the lowest misses, and answered overloaded only when nothing fits; default: no deadline")
        ("watch-data", po::value(&watchData), "seconds between checks of the manifest and every file it names (0.05..3600; needs --manifest); a change that has stayed the same for one check is re-processed through the cache (unchanged layers are read back), off the render threads, and swapped in on every worker between frames; a file that does not process leaves the old data serving (see /api/status dataset.error); default: not watched")
        ("log-level", po::value(&logLevel), "trace, debug, info, warn, error or off");
    // clang-format on
    po::variables_map values;
    try {
        po::store(po::parse_command_line(argc, argv, description), values);
        po::notify(values);
        if (port < 0 || port > 65535) {
            throw po::error("--port must be 0..65535, not " + std::to_string(port));
        }
    } catch (const po::error& error) {
        std::cerr << "marion-server: " << error.what() << "\n(see marion-server --help)\n";
        return 2;
    }
    if (values.count("help") != 0) {
        std::cout << description << "\n";
        return 0;
    }
    try {
        marion::configureLogging(logLevel);
        if (values.count("list-devices") != 0) {
            for (const marion::DeviceInfo& device : marion::enumerateDevices()) {
                std::cout << device.describe() << "\n";
            }
            return 0;
        }
        raiseDescriptorLimit(config.maxConnections);
        if (const char* faults = std::getenv("MARION_FAULTS"); faults != nullptr && *faults) {
            // For the fault-injection tests; never set in production.
            marion::faults::configure(faults);
            spdlog::warn("fault injection is on (MARION_FAULTS={}): this server fails on purpose",
                         marion::faults::describe());
        }
        const std::optional<marion::balancer::Policy> policy =
            marion::balancer::parsePolicy(balancerName);
        if (!policy) {
            throw marion::ConfigError(
                "--balancer must be cost, least-queue or round-robin, not \"" + balancerName +
                "\"");
        }
        config.balancer = *policy;
        if (costSettings != "on" && costSettings != "off") {
            throw marion::ConfigError("--cost-settings must be on or off, not \"" + costSettings +
                                      "\"");
        }
        config.sampleCostSettings = costSettings == "on";
        config.port = static_cast<std::uint16_t>(port);
        config.idleTimeout = std::chrono::seconds(idleSeconds);
        config.headerTimeout = std::chrono::seconds(headerSeconds);
        config.drainTimeout = std::chrono::seconds(drainSeconds);
        config.manifest = manifest;
        config.dataScene = dataScene;
        config.presets = presets;
        config.renderJobsDir = renderJobsDir;
        config.renderScene = renderScene;
        if (values.count("watch-data") != 0) {
            config.watchData = watchData;
        }
        if (values.count("deadline-ms") != 0) {
            config.deadlineMs = deadline;
        }
        config.webRoot = webRoot;
        config.shaders = shaderDir;
        config.allowedOrigins = splitList(origins);
        if (values.count("no-cache") == 0) {
            config.cache = cacheDir.empty() ? marion::ProcessedCache::defaultDirectory()
                                            : std::filesystem::path(cacheDir);
            config.costCache =
                costCacheDir.empty() ? config.cache / "costs" : std::filesystem::path(costCacheDir);
        }
        config.operatorToken =
            bearerToken("MARION_OPERATOR_TOKEN", "--operator-token-file", "operator", tokenFile);
        config.authorToken =
            bearerToken("MARION_AUTHOR_TOKEN", "--author-token-file", "author", authorTokenFile);
        if (!config.authorToken.empty() && config.authorToken == config.operatorToken) {
            throw marion::ConfigError("the author token is the operator token: give illustrators "
                                      "a token of their own, which cannot drain the server");
        }
        const PortFile portFileWriter(portFile);
        marion::server::RenderServer server(config);
        return server.run([&portFileWriter](const std::string& url) {
            portFileWriter.write(url);
            std::cout << "listening on " << url << std::endl;
        });
    } catch (const marion::Error& error) {
        std::cerr << "marion-server: " << error.what() << "\n";
        return 1;
    } catch (const std::exception& error) {
        std::cerr << "marion-server: " << error.what() << "\n";
        return 1;
    }
}
