#pragma once
// A processed cell: one dataset per manifest layer, immutable once built and
// shared read-only by every worker (each worker uploads its own GPU copy).
// A new scan or recipe produces a new CellData; it never changes in place.

#include <marion/core/Export.h>
#include <marion/data/FibreSet.h>
#include <marion/data/Manifest.h>
#include <marion/data/Mesh.h>
#include <marion/data/Volume.h>

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace marion {

struct CellLayer {
    std::string name;
    LayerKind kind = LayerKind::Surface;
    // Exactly one is set, by kind.
    std::shared_ptr<const Mesh> mesh;
    std::shared_ptr<const FibreSet> fibres;
    std::shared_ptr<const Volume> volume;
    // Hash of the layer's input bytes, recipe and code version: its identity.
    std::string key;
};

struct CellData {
    std::string name;
    std::string cell; // the layer that bounds the cell (the manifest's "cell"), or empty
    std::vector<CellLayer> layers; // in manifest order
    // Increases with every data update of a live cell; part of frame-cache keys.
    std::uint64_t version = 1;

    // The layer called `layerName`, or nullptr.
    [[nodiscard]] MARION_EXPORT const CellLayer* find(std::string_view layerName) const noexcept;
    // Bounds of every layer's geometry together, in µm.
    [[nodiscard]] MARION_EXPORT Bounds bounds() const noexcept;
};

} // namespace marion
