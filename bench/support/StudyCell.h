#pragma once
// The cell a study renders: the built-in one, Allen's cell06 from
// ../shared/data, or any manifest; processed through the processed-data
// cache, so a second run starts at once.

#include <marion/core/Error.h>
#include <marion/data/BuiltinCell.h>
#include <marion/data/Manifest.h>
#include <marion/data/ProcessedCache.h>
#include <marion/processing/CellProcessing.h>

#include <filesystem>
#include <memory>
#include <string>

namespace marion::bench {

// `which`: "builtin", "cell06" (throws ConfigError when ../shared/data lacks
// it) or a manifest's path.
[[nodiscard]] inline std::shared_ptr<const CellData> loadStudyCell(const std::string& which) {
    ProcessedCache cache(ProcessedCache::defaultDirectory());
    if (which == "builtin") {
        return processCell(makeBuiltinCell().manifest, &cache);
    }
    std::filesystem::path manifest = which;
    if (which == "cell06") {
        manifest = std::filesystem::path(MARION_SHARED_DATA_DIR) /
                   "allen-hipsc-cell06/cell06.manifest.json";
        if (!std::filesystem::exists(manifest)) {
            throw ConfigError(manifest.string() + " is absent; pass --cell builtin or a manifest");
        }
    }
    return processCell(readManifest(manifest), &cache);
}

} // namespace marion::bench
