#pragma once
// The web client's files under one root folder: a request target becomes a
// file inside the root or a refusal. Percent-escapes are decoded once;
// "..", NUL, backslashes and symbolic links that lead outside the root are
// refused; a folder serves its index.html or nothing (never a listing).

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace marion::server {

struct StaticFile {
    int status = 200; // 200, or 400 / 403 / 404 with no file
    std::filesystem::path path;
    std::string mimeType;
    std::string reason; // why, for a refusal
};

class StaticFiles {
public:
    // Serves files under `root` (need not exist: then every request is 404).
    explicit StaticFiles(std::filesystem::path root);

    // Resolves a request target such as "/", "/app.js?v=3" or "/img/a%20b.png".
    [[nodiscard]] StaticFile resolve(std::string_view target) const;

    [[nodiscard]] const std::filesystem::path& root() const noexcept { return mRoot; }

private:
    std::filesystem::path mRoot; // canonical, or empty when it does not exist
};

// `text` with its percent-escapes decoded; nullopt for a malformed escape.
[[nodiscard]] std::optional<std::string> percentDecode(std::string_view text);

// The MIME type for a file name's extension (lower-cased), or
// "application/octet-stream".
[[nodiscard]] std::string mimeTypeFor(const std::filesystem::path& path);

} // namespace marion::server
