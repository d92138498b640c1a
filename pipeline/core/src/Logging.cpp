#include <marion/core/Error.h>
#include <marion/core/Logging.h>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <array>
#include <cstdlib>
#include <string>

namespace marion {

void configureLogging(std::string_view level) {
    std::string name(level);
    if (name.empty()) {
        const char* env = std::getenv("MARION_LOG_LEVEL");
        name = env != nullptr && *env != '\0' ? env : "info";
    }
    constexpr std::array<std::string_view, 6> valid{"trace", "debug", "info",
                                                    "warn",  "error", "off"};
    bool known = false;
    for (const std::string_view candidate : valid) {
        known = known || candidate == name;
    }
    if (!known) {
        throw ConfigError("log level \"" + name +
                          "\" is not one of trace, debug, info, warn, error, off");
    }
    auto logger = spdlog::get("marion");
    if (!logger) {
        logger = spdlog::stderr_color_mt("marion");
        logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%-5l%$ [%t] %v");
        spdlog::set_default_logger(logger);
    }
    spdlog::set_level(spdlog::level::from_str(name));
}

} // namespace marion
