#pragma once
// Processed layers cached on disk, keyed by a hash of the inputs' bytes, the
// recipe and the code version, so a second start reuses them. Every entry
// carries a checksum; a corrupt or truncated one is detected, deleted and
// rebuilt. The cache is an optimisation: failing to write it is logged, never
// fatal.

#include <marion/core/Export.h>
#include <marion/data/CellData.h>

#include <filesystem>
#include <optional>
#include <string>

namespace marion {

enum class CacheLookup : std::uint8_t { Hit, Miss, Corrupt };

class MARION_EXPORT ProcessedCache {
public:
    // Entries live in `directory`, created when missing; throws IoError when
    // it cannot be.
    explicit ProcessedCache(std::filesystem::path directory);

    // The cached dataset of `key` for a layer of `kind` (name and key set),
    // or nullopt; `lookup` says whether it was a hit, a miss or a corrupt
    // entry (which is deleted).
    [[nodiscard]] std::optional<CellLayer> load(const std::string& key, LayerKind kind,
                                                CacheLookup* lookup = nullptr) const;
    // Stores `layer` under its key, atomically.
    void store(const CellLayer& layer) const;

    [[nodiscard]] const std::filesystem::path& directory() const noexcept { return mDirectory; }
    [[nodiscard]] std::filesystem::path entryPath(const std::string& key) const;

    // $MARION_CACHE_DIR, else $XDG_CACHE_HOME/marion, else ~/.cache/marion,
    // else <temp>/marion-cache.
    [[nodiscard]] static std::filesystem::path defaultDirectory();

private:
    std::filesystem::path mDirectory;
};

} // namespace marion
