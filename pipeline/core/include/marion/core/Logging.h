#pragma once
// One log for every Marion program: stderr (stdout carries program output
// such as the "listening on" line), with the thread's name in each line.

#include <marion/core/Export.h>

#include <string_view>

namespace marion {

// Routes the log to stderr at `level` ("trace", "debug", "info", "warn",
// "error", "off"); an empty level reads MARION_LOG_LEVEL, else "info".
// Throws ConfigError naming the valid levels for any other value.
MARION_EXPORT void configureLogging(std::string_view level = {});

} // namespace marion
