// The server's configuration checked whole before anything starts: every
// flag a typo can break says which flag and what it must be.
#include "OriginPolicy.h"
#include "RenderService.h"

#include <marion/core/Error.h>
#include <marion/server/RenderServer.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <string>
#include <string_view>

namespace marion::server {

void ServerConfig::validate() const {
    const auto require = [](bool ok, const std::string& message) {
        if (!ok) {
            throw ConfigError(message);
        }
    };
    require(workers >= 0 && workers <= 256,
            "--workers must be 0..256 (0: one per device), not " + std::to_string(workers));
    require(ioThreads >= 1 && ioThreads <= 64,
            "--io-threads must be 1..64, not " + std::to_string(ioThreads));
    require(jpegQuality >= 1 && jpegQuality <= 100,
            "--jpeg-quality must be 1..100, not " + std::to_string(jpegQuality));
    require(encodeThreads >= 0 && encodeThreads <= 64,
            "--encode-threads must be 0..64 (0: twice the cores per worker, at most 4), not " +
                std::to_string(encodeThreads));
    require(maxWidth >= 16 && maxWidth <= 16384,
            "--max-width must be 16..16384, not " + std::to_string(maxWidth));
    require(maxHeight >= 16 && maxHeight <= 16384,
            "--max-height must be 16..16384, not " + std::to_string(maxHeight));
    require(maxPixels >= 256 && maxPixels <= 16384LL * 16384,
            "--max-pixels must be 256..268435456, not " + std::to_string(maxPixels));
    require(h264Encoder == "auto" || h264Encoder == "libx264" || h264Encoder == "h264_nvenc" ||
                h264Encoder == "off",
            "--h264-encoder must be auto, libx264, h264_nvenc or off, not \"" + h264Encoder + "\"");
    {
        static constexpr std::array<std::string_view, 6> PRESETS{
            "ultrafast", "superfast", "veryfast", "faster", "fast", "medium"};
        require(std::find(PRESETS.begin(), PRESETS.end(), h264Preset) != PRESETS.end(),
                "--h264-preset must be one of ultrafast, superfast, veryfast, faster, fast, "
                "medium, not \"" +
                    h264Preset + "\"");
    }
    require(maxMessageBytes >= 1024 && maxMessageBytes <= 16u * 1024u * 1024u,
            "--max-message-bytes must be 1024..16777216, not " + std::to_string(maxMessageBytes));
    require(maxRenderRate > 0.0 && maxRenderRate <= 10000.0,
            "--max-render-rate must be in (0, 10000], not " + std::to_string(maxRenderRate));
    require(maxConnections >= 1, "--max-connections must be at least 1");
    require(idleTimeout.count() >= 1, "--idle-timeout must be at least 1 second");
    require(maxPendingBytes >= 1024 * 1024, "--max-pending-bytes must be at least 1 MiB");
    require(tcpUnsentBytes == 0 ||
                (tcpUnsentBytes >= 4096 && tcpUnsentBytes <= 64u * 1024u * 1024u),
            "--tcp-unsent-bytes must be 0 (the kernel's default) or 4096..67108864, not " +
                std::to_string(tcpUnsentBytes));
    require(maxQueuePerWorker >= 1, "--max-queue must be at least 1");
    require(sampleViews >= 1 && sampleViews <= 64,
            "--sample-views must be 1..64, not " + std::to_string(sampleViews));
    require(sampleRepeats >= 1 && sampleRepeats <= 64,
            "--sample-repeats must be 1..64, not " + std::to_string(sampleRepeats));
    require(std::isfinite(tourGrace) && tourGrace >= 0.0 && tourGrace <= 3600.0,
            "--tour-grace must be 0..3600 seconds, not " + std::to_string(tourGrace));
    require(std::isfinite(watchShaders) && watchShaders >= 0.0 && watchShaders <= 3600.0,
            "--watch-shaders must be 0..3600 seconds, not " + std::to_string(watchShaders));
    require(std::isfinite(watchScenes) && watchScenes >= 0.0 && watchScenes <= 3600.0,
            "--watch-scenes must be 0..3600 seconds, not " + std::to_string(watchScenes));
    require(std::isfinite(watchPresets) && watchPresets >= 0.0 && watchPresets <= 3600.0,
            "--watch-presets must be 0..3600 seconds, not " + std::to_string(watchPresets));
    if (watchData) {
        require(std::isfinite(*watchData) && *watchData >= 0.05 && *watchData <= 3600.0,
                "--watch-data must be 0.05..3600 seconds, not " + std::to_string(*watchData));
        require(!manifest.empty(), "--watch-data needs --manifest: the built-in cell is made in "
                                   "code and has no files to watch");
    }
    require(std::isfinite(renderJobRetention) && renderJobRetention >= 0.0 &&
                renderJobRetention <= 30.0 * 24 * 3600,
            "--render-job-retention must be 0..2592000 seconds, not " +
                std::to_string(renderJobRetention));
    require(std::isfinite(frameCacheMb) && frameCacheMb >= 0.0 && frameCacheMb <= 1024.0 * 1024.0,
            "--frame-cache-mb must be 0..1048576, not " + std::to_string(frameCacheMb));
    require(parseReprojectPolicy(reproject).has_value(),
            "--reproject must be off, busy or always, not \"" + reproject + "\"");
    require(std::isfinite(reprojectWaitMs) && reprojectWaitMs >= 0.0 && reprojectWaitMs <= 60000.0,
            "--reproject-wait-ms must be 0..60000, not " + std::to_string(reprojectWaitMs));
    require(std::isfinite(reprojectMaxDeg) && reprojectMaxDeg > 0.0 && reprojectMaxDeg <= 45.0,
            "--reproject-max-deg must be in (0, 45], not " + std::to_string(reprojectMaxDeg));
    require(std::isfinite(reprojectMaxDolly) && reprojectMaxDolly >= 0.0 &&
                reprojectMaxDolly <= 1.0,
            "--reproject-max-dolly must be 0..1 (|ln| of the distance ratio), not " +
                std::to_string(reprojectMaxDolly));
    if (deadlineMs) {
        require(std::isfinite(*deadlineMs) && *deadlineMs >= 1.0 && *deadlineMs <= 60000.0,
                "--deadline-ms must be 1..60000, not " + std::to_string(*deadlineMs));
        require(balancer == balancer::Policy::Cost,
                "--deadline-ms needs --balancer cost: the cost table predicts what fits");
    }
    if (!presets.empty()) {
        std::error_code error;
        require(std::filesystem::is_directory(presets, error),
                "--presets " + presets.string() + " is not a folder" +
                    (error ? " (" + error.message() + ")" : std::string()));
    }
    require(headerTimeout.count() >= 1 && headerTimeout.count() <= 3600,
            "--header-timeout must be 1..3600 seconds, not " +
                std::to_string(headerTimeout.count()));
    [[maybe_unused]] const OriginPolicy origins(allowedOrigins); // throws naming a bad entry
}

} // namespace marion::server
