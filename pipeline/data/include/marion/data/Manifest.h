#pragma once
// The manifest: a JSON file that describes one cell, its layers, where each
// layer's data comes from and how it is processed. It is the contract every
// host application uses (docs/manifest.md has the full description and a JSON
// Schema, docs/manifest.schema.json).

#include <marion/core/Export.h>

#include <glm/vec3.hpp>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace marion {

class Volume;

// How a layer is drawn: an illustrated surface, screen-space metaball fibres
// or a ray-cast volume.
enum class LayerKind : std::uint8_t { Surface, Fibres, Volume };
enum class SourceKind : std::uint8_t { Volume, Slices, Mesh, Fibres, Memory };
enum class SourceUnits : std::uint8_t { Micrometre, Voxel };
// What a seeded watershed floods: the distance to the mask's border (touching
// round objects split at their necks) or the intensity (dark first).
enum class WatershedField : std::uint8_t { Distance, Intensity };

// "surface", "fibres", "volume".
[[nodiscard]] MARION_EXPORT const char* layerKindName(LayerKind kind) noexcept;

struct LayerSource {
    SourceKind kind = SourceKind::Volume;
    std::filesystem::path path;                  // absolute, resolved against the manifest's folder
    int channel = 0;                             // volume and slices sources
    SourceUnits units = SourceUnits::Micrometre; // mesh and fibres sources
    // SourceKind::Memory: a volume made in the process (the built-in cell),
    // produced on first use by `generate` (so a warm cache never makes it)
    // and identified for the cache by `memoryKey`.
    std::function<std::shared_ptr<const Volume>()> generate;
    std::string memoryKey;
    // Resolution level of a multiscale (OME-Zarr) source; nullopt: the finest
    // that fits the volume limit.
    std::optional<int> level;
};

// Processing parameters of one layer; the manifest's "process" object
// overrides the defaults of its kind and source (docs/manifest.md).
struct Recipe {
    std::optional<double> threshold;    // empty: Otsu's threshold
    glm::vec3 smoothingUm{0.0f};        // Gaussian sigma before iso-surface / skeleton
    float isoValue = 0.5f;              // on the smoothed 0/1 mask
    float resampleUm = 0.0f;            // isotropic grid for the iso-surface; 0 keeps the voxels
    float minComponentUm3 = 0.0f;       // mask components below this are noise
    bool keepLargest = false;           // keep only the largest component
    int surfaceSmoothingIterations = 0; // Taubin iterations
    std::size_t targetTriangles = 0;    // simplification target; 0 keeps all
    float minSpurUm = 0.0f;             // skeleton spurs shorter than this are pruned
    float upsampleUm = 0.0f;            // centre-line spacing after up-sampling; 0 keeps
    float fibreSmoothingUm = 0.0f;      // Gaussian sigma along centre-lines
    float minLengthUm = 0.0f;           // shorter fibres are dropped
    // Fibres from a volume: Hessian tubeness at this scale (µm) gates the mask
    // before thinning, so plates and blobs do not become centre-lines; 0 = off.
    float tubenessUm = 0.0f;
    float tubenessMin = 0.0f; // 0..1: the least tubeness a kept voxel has
    WatershedField watershed = WatershedField::Distance; // with LayerSpec::seeds
};

// Which object of a surface layer's mask becomes the layer ("select").
enum class SelectMode : std::uint8_t {
    All,        // every component ("keep_largest": false)
    Largest,    // the largest component (the default)
    Centre,     // the component nearest the stack's centre
    Label,      // the voxels of value `label` exactly (an instance-label volume)
    Containing, // the component holding `layer`'s centroid
};

struct Selection {
    SelectMode mode = SelectMode::Largest;
    std::uint32_t label = 0; // SelectMode::Label
    std::string layer;       // SelectMode::Containing
};

struct LayerSpec {
    std::string name; // free; becomes the parameter prefix ("mitochondria.visible")
    LayerKind kind = LayerKind::Surface;
    LayerSource source;
    Recipe recipe;
    Selection select; // surfaces from a volume
    // Surfaces from a volume: the mask is split by a seeded watershed from the
    // components of this layer's thresholded mask; empty: not split.
    std::string seeds;
    // The surface layer this one is kept inside (the manifest's "cell" unless
    // "within" says otherwise); empty: not bounded.
    std::string within;
    float withinMarginUm = 0.3f; // the bound is dilated by this much
};

struct Manifest {
    std::string name;
    std::string cell;                     // the surface layer that bounds the cell; empty: none
    std::optional<glm::vec3> voxelSizeUm; // overrides the files' metadata when given
    std::vector<LayerSpec> layers;
    std::filesystem::path file; // the manifest itself, or empty for one made in code

    // The layer called `name`, or nullptr.
    [[nodiscard]] MARION_EXPORT const LayerSpec* find(std::string_view layerName) const noexcept;
    // The layers in an order where every layer comes after those it depends
    // on at the same stage (selection: "containing"; bounds: "within").
    // parseManifest has rejected cycles, so this always succeeds for a
    // parsed manifest; throws DataError naming the cycle for one made in code.
    [[nodiscard]] MARION_EXPORT std::vector<std::size_t> selectionOrder() const;
    [[nodiscard]] MARION_EXPORT std::vector<std::size_t> boundOrder() const;
};

// The default recipe of a layer of `kind` fed by a source of `source`.
[[nodiscard]] MARION_EXPORT Recipe defaultRecipe(LayerKind kind, SourceKind source) noexcept;

// Parses and validates manifest JSON. Relative paths resolve against
// `baseDirectory`; `fileName` names the manifest in errors. Throws
// DataFileError whose `where` is the JSON path of the offending entry
// ("layers[2].source.channel") and whose `why` says what is wrong.
[[nodiscard]] MARION_EXPORT Manifest parseManifest(std::string_view json,
                                                   const std::filesystem::path& baseDirectory,
                                                   const std::string& fileName);

// Reads and parses a manifest file; throws IoError or DataFileError.
[[nodiscard]] MARION_EXPORT Manifest readManifest(const std::filesystem::path& file);

// "all", "largest", "centre", "label" or "containing".
[[nodiscard]] MARION_EXPORT const char* selectModeName(SelectMode mode) noexcept;

// The recipe as canonical JSON text (sorted keys, fixed number format): part
// of the processed-data cache key.
[[nodiscard]] MARION_EXPORT std::string canonicalRecipe(const LayerSpec& layer);

} // namespace marion
