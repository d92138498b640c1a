#pragma once
// Whole-file reads and atomic writes with errors that name the path and the
// operating system's reason.

#include <marion/core/Export.h>

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <system_error>
#include <vector>

namespace marion {

// The file's bytes; throws IoError when it cannot be opened or read.
[[nodiscard]] MARION_EXPORT std::vector<std::uint8_t>
readFileBytes(const std::filesystem::path& path);
// The file's text; throws IoError when it cannot be opened or read.
[[nodiscard]] MARION_EXPORT std::string readFileText(const std::filesystem::path& path);
// Writes `bytes` to a temporary file beside `path`, flushes it to disk and
// renames it over `path`, so readers never see a partial file and a crash
// leaves the old bytes or the new. Throws IoError naming the path, with the
// system's error code (IoError::outOfSpace() for a full disk); the file at
// `path` is then as it was and no temporary file is left.
MARION_EXPORT void writeFileAtomically(const std::filesystem::path& path,
                                       std::span<const std::uint8_t> bytes);

// Writes all of `bytes` to the open descriptor `fd` (a file or a pipe),
// through short writes and interrupted calls; the error that stopped it
// (EPIPE: the reader has gone), or none.
[[nodiscard]] MARION_EXPORT std::error_code writeAll(int fd, std::span<const std::uint8_t> bytes);

// Where a program finds a folder it ships with (shaders, scene plugins, the
// web client): the environment variable `env` when set, else
// <prefix>/`installed` when that folder exists, <prefix> being the folder
// above the running executable's (an install tree: bin/ beside share/ and
// lib/), else `buildTree` (the source or build folder it was built from).
[[nodiscard]] MARION_EXPORT std::filesystem::path
shippedFolder(const char* env, const std::filesystem::path& installed,
              const std::filesystem::path& buildTree);

} // namespace marion
