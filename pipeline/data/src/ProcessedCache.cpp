#include <marion/core/ContentHash.h>
#include <marion/core/Error.h>
#include <marion/core/FaultInjection.h>
#include <marion/core/FileIo.h>
#include <marion/data/DatasetCodec.h>
#include <marion/data/ProcessedCache.h>

#include <spdlog/spdlog.h>

#include <cstdlib>
#include <cstring>

namespace marion {
namespace {

// Entry layout: magic, format version, layer kind, payload size, payload
// checksum (XXH3-64), payload (DatasetCodec). Bump the version when the
// layout or the codec changes.
constexpr char MAGIC[4] = {'M', 'R', 'N', 'C'};
constexpr std::uint32_t FORMAT_VERSION = 1;
constexpr std::size_t HEADER_BYTES = 4 + 4 + 4 + 8 + 8;

template <class T> void append(std::vector<std::uint8_t>& out, const T& value) {
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(&value);
    out.insert(out.end(), bytes, bytes + sizeof(T));
}

template <class T> T read(const std::vector<std::uint8_t>& bytes, std::size_t at) {
    T value;
    std::memcpy(&value, bytes.data() + at, sizeof(T));
    return value;
}

} // namespace

ProcessedCache::ProcessedCache(std::filesystem::path directory)
    : mDirectory(std::move(directory)) {
    std::error_code ec;
    std::filesystem::create_directories(mDirectory, ec);
    if (ec || !std::filesystem::is_directory(mDirectory)) {
        throw IoError("cannot use " + mDirectory.string() +
                      " as the processed-data cache: " + (ec ? ec.message() : "not a folder"));
    }
}

std::filesystem::path ProcessedCache::entryPath(const std::string& key) const {
    return mDirectory / (key + ".mcache");
}

std::optional<CellLayer> ProcessedCache::load(const std::string& key, LayerKind kind,
                                              CacheLookup* lookup) const {
    const auto set = [lookup](CacheLookup value) {
        if (lookup != nullptr) {
            *lookup = value;
        }
    };
    const std::filesystem::path path = entryPath(key);
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) {
        set(CacheLookup::Miss);
        return std::nullopt;
    }
    const auto corrupt = [&](const std::string& why) -> std::optional<CellLayer> {
        spdlog::warn("processed-data cache entry {} is corrupt ({}); rebuilding it", path.string(),
                     why);
        std::error_code ignored;
        std::filesystem::remove(path, ignored);
        set(CacheLookup::Corrupt);
        return std::nullopt;
    };
    std::vector<std::uint8_t> bytes;
    try {
        if (faults::fire("cache-read")) {
            throw IoError(path.string() + ": input/output error (injected fault cache-read)");
        }
        bytes = readFileBytes(path);
    } catch (const IoError& error) {
        return corrupt(error.what());
    }
    if (bytes.size() < HEADER_BYTES || std::memcmp(bytes.data(), MAGIC, 4) != 0) {
        return corrupt("no entry header");
    }
    if (read<std::uint32_t>(bytes, 4) != FORMAT_VERSION) {
        return corrupt("written by another version of Marion");
    }
    if (read<std::uint32_t>(bytes, 8) != static_cast<std::uint32_t>(kind)) {
        return corrupt("holds another kind of layer");
    }
    const auto size = read<std::uint64_t>(bytes, 12);
    if (size != bytes.size() - HEADER_BYTES) {
        return corrupt("truncated: " + std::to_string(bytes.size() - HEADER_BYTES) + " of " +
                       std::to_string(size) + " payload bytes");
    }
    const std::span<const std::uint8_t> payload(bytes.data() + HEADER_BYTES, size);
    if (checksum64(payload) != read<std::uint64_t>(bytes, 20)) {
        return corrupt("checksum mismatch");
    }
    CellLayer layer;
    layer.kind = kind;
    layer.key = key;
    try {
        switch (kind) {
        case LayerKind::Surface:
            layer.mesh = std::make_shared<const Mesh>(decodeMesh(payload, path.string()));
            break;
        case LayerKind::Fibres:
            layer.fibres = std::make_shared<const FibreSet>(decodeFibres(payload, path.string()));
            break;
        case LayerKind::Volume:
            layer.volume = std::make_shared<const Volume>(decodeVolume(payload, path.string()));
            break;
        }
    } catch (const DataError& error) {
        return corrupt(error.what());
    }
    set(CacheLookup::Hit);
    return layer;
}

void ProcessedCache::store(const CellLayer& layer) const {
    std::vector<std::uint8_t> payload;
    switch (layer.kind) {
    case LayerKind::Surface:
        payload = encodeMesh(*layer.mesh);
        break;
    case LayerKind::Fibres:
        payload = encodeFibres(*layer.fibres);
        break;
    case LayerKind::Volume:
        payload = encodeVolume(*layer.volume);
        break;
    }
    std::vector<std::uint8_t> entry;
    entry.reserve(HEADER_BYTES + payload.size());
    entry.insert(entry.end(), MAGIC, MAGIC + 4);
    append(entry, FORMAT_VERSION);
    append(entry, static_cast<std::uint32_t>(layer.kind));
    append(entry, static_cast<std::uint64_t>(payload.size()));
    append(entry, checksum64(payload));
    entry.insert(entry.end(), payload.begin(), payload.end());
    try {
        if (faults::fire("cache-write")) {
            throw IoError(entryPath(layer.key).string() +
                          ": no space left on device (injected fault cache-write)");
        }
        writeFileAtomically(entryPath(layer.key), entry);
    } catch (const IoError& error) {
        spdlog::warn("cannot write the processed-data cache: {}", error.what());
    }
}

std::filesystem::path ProcessedCache::defaultDirectory() {
    if (const char* dir = std::getenv("MARION_CACHE_DIR"); dir != nullptr && *dir != '\0') {
        return dir;
    }
    if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg != nullptr && *xdg != '\0') {
        return std::filesystem::path(xdg) / "marion";
    }
    if (const char* home = std::getenv("HOME"); home != nullptr && *home != '\0') {
        return std::filesystem::path(home) / ".cache" / "marion";
    }
    return std::filesystem::temp_directory_path() / "marion-cache";
}

} // namespace marion
