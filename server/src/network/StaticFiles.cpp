#include "StaticFiles.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <optional>
#include <system_error>
#include <utility>

namespace marion::server {

namespace fs = std::filesystem;

namespace {

int hexValue(char c) {
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

} // namespace

std::optional<std::string> percentDecode(std::string_view text) {
    std::string out;
    out.reserve(text.size());
    for (std::size_t i = 0; i < text.size(); ++i) {
        if (text[i] != '%') {
            out += text[i];
            continue;
        }
        if (i + 2 >= text.size()) {
            return std::nullopt;
        }
        const int high = hexValue(text[i + 1]);
        const int low = hexValue(text[i + 2]);
        if (high < 0 || low < 0) {
            return std::nullopt;
        }
        out += static_cast<char>(high * 16 + low);
        i += 2;
    }
    return out;
}

namespace {

StaticFile refuse(int status, std::string reason) {
    StaticFile file;
    file.status = status;
    file.reason = std::move(reason);
    return file;
}

bool within(const fs::path& root, const fs::path& path) {
    const auto [rootEnd, pathIt] =
        std::mismatch(root.begin(), root.end(), path.begin(), path.end());
    return rootEnd == root.end();
}

} // namespace

StaticFiles::StaticFiles(fs::path root) {
    std::error_code error;
    fs::path canonical = fs::canonical(root, error);
    if (!error && fs::is_directory(canonical, error)) {
        mRoot = std::move(canonical);
    }
}

StaticFile StaticFiles::resolve(std::string_view target) const {
    const std::size_t query = target.find_first_of("?#");
    std::string_view rawPath = target.substr(0, query);
    if (rawPath.empty() || rawPath.front() != '/') {
        return refuse(400, "the request target must start with '/'");
    }
    const std::optional<std::string> decoded = percentDecode(rawPath);
    if (!decoded) {
        return refuse(400, "the request target has a malformed percent-escape");
    }
    const std::string& path = *decoded;
    if (path.find('\0') != std::string::npos || path.find('\\') != std::string::npos) {
        return refuse(400, "the request target holds a NUL or a backslash");
    }
    // Every segment checked before the file system is asked anything.
    std::size_t start = 1;
    while (start <= path.size()) {
        const std::size_t end = std::min(path.find('/', start), path.size());
        const std::string_view segment = std::string_view(path).substr(start, end - start);
        if (segment == "..") {
            return refuse(403, "the request target leaves the web root");
        }
        if (!segment.empty() && segment.front() == '.' && segment != ".") {
            return refuse(404, "hidden files are not served");
        }
        start = end + 1;
    }
    if (mRoot.empty()) {
        return refuse(404, "this server has no web root");
    }
    fs::path file = mRoot / fs::path(path.substr(1)).lexically_normal();
    std::error_code error;
    if (fs::is_directory(file, error)) {
        file /= "index.html";
    }
    const fs::path canonical = fs::canonical(file, error);
    if (error || !fs::is_regular_file(canonical, error)) {
        return refuse(404, "no such file");
    }
    if (!within(mRoot, canonical)) {
        return refuse(403, "the file lies outside the web root");
    }
    StaticFile found;
    found.path = canonical;
    found.mimeType = mimeTypeFor(canonical);
    return found;
}

std::string mimeTypeFor(const fs::path& path) {
    std::string extension = path.extension().string();
    std::transform(extension.begin(), extension.end(), extension.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    static constexpr std::array<std::pair<const char*, const char*>, 18> TYPES{{
        {".html", "text/html; charset=utf-8"},
        {".htm", "text/html; charset=utf-8"},
        {".js", "text/javascript; charset=utf-8"},
        {".mjs", "text/javascript; charset=utf-8"},
        {".css", "text/css; charset=utf-8"},
        {".json", "application/json"},
        {".webmanifest", "application/manifest+json"},
        {".svg", "image/svg+xml"},
        {".png", "image/png"},
        {".jpg", "image/jpeg"},
        {".jpeg", "image/jpeg"},
        {".ico", "image/x-icon"},
        {".webp", "image/webp"},
        {".woff2", "font/woff2"},
        {".wasm", "application/wasm"},
        {".txt", "text/plain; charset=utf-8"},
        {".map", "application/json"},
        {".md", "text/markdown; charset=utf-8"},
    }};
    for (const auto& [ext, type] : TYPES) {
        if (extension == ext) {
            return type;
        }
    }
    return "application/octet-stream";
}

} // namespace marion::server
