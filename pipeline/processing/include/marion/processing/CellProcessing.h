#pragma once
// The data scene's work (paper §3.2, §4.1.2): every layer of a manifest read
// from its source and run through its recipe (threshold, iso-surface,
// skeleton, smoothing) into an immutable CellData, through the processed-data
// cache when one is given.

#include <marion/core/Error.h>
#include <marion/core/Export.h>
#include <marion/data/CellData.h>
#include <marion/data/Manifest.h>
#include <marion/data/ProcessedCache.h>

#include <memory>
#include <string>
#include <vector>

namespace marion {

// A layer failed to load or process; what() names the layer and carries the
// cause, which names the file and where it broke.
class MARION_EXPORT LayerProcessingError : public DataError {
public:
    LayerProcessingError(std::string layer, const std::string& cause);
    [[nodiscard]] const std::string& layer() const noexcept { return mLayer; }

private:
    std::string mLayer;
};

struct LayerReport {
    std::string name;
    bool fromCache = false;
    double seconds = 0.0;
};

struct CellReport {
    std::vector<LayerReport> layers;
    double seconds = 0.0;
};

// Bumped whenever a processing algorithm's output changes, so stale cache
// entries are never reused.
inline constexpr const char* PROCESSING_VERSION = "marion-processing/4";

// The identity of a layer: a hash of its input bytes (or a memory source's
// key), its recipe, the manifest's voxel size and PROCESSING_VERSION, and the
// same of every layer it depends on (its bound, seeds and selection). Reads
// and hashes the input files; throws IoError when one cannot be read.
[[nodiscard]] MARION_EXPORT std::string layerKey(const Manifest& manifest, const LayerSpec& layer);

// Processes every layer of `manifest`, reusing and filling `cache` when it is
// not null. The result is the caller's to stamp (version) and then share as
// const. Throws LayerProcessingError for the first layer that fails.
[[nodiscard]] MARION_EXPORT std::unique_ptr<CellData>
processCell(const Manifest& manifest, const ProcessedCache* cache = nullptr,
            CellReport* report = nullptr);

// The figures a biologist checks, as summary.json: {"name", "layers": [...]}
// in manifest order; per surface layer vertices, triangles, area_um2,
// volume_um3, watertight; per fibre layer fibres, vertices, total_length_um;
// per volume layer dims, value_range, voxel_size_um.
[[nodiscard]] MARION_EXPORT std::string summarizeCell(const CellData& cell);

} // namespace marion
