#pragma once
// The steps of a layer's recipe that processCell strings together
// (docs/manifest.md, "Recipes"): masks, crops, centroids, and the fibre and
// surface chains. Private to the processing stage.

#include <marion/data/CellData.h>
#include <marion/data/FibreSet.h>
#include <marion/data/Manifest.h>
#include <marion/data/Mesh.h>
#include <marion/data/Volume.h>

#include <glm/vec3.hpp>

#include <cstddef>
#include <optional>
#include <string>

namespace marion::detail {

// Whether a source is a volume (a file, slices, or made in memory).
[[nodiscard]] bool fromVolume(const LayerSource& source);

// Voxels in `um3` at the volume's voxel size, at least one.
[[nodiscard]] std::size_t voxelsIn(float um3, const Volume& volume);

// The recipe's threshold, or Otsu's of `volume`.
[[nodiscard]] double threshold(const Recipe& recipe, const Volume& volume);

// The mask a layer's recipe thresholds its volume into, before any
// selection: what "seeds" split another layer with.
[[nodiscard]] Volume thresholdedMask(const Volume& volume, const LayerSpec& layer);

// The non-zero box of a UInt8 `mask` grown by `marginUm` plus two voxels on
// every side (within the stack), as its own volume placed where it was; the
// mask itself when the box is most of it or the mask is empty.
[[nodiscard]] Volume cropToContent(const Volume& mask, float marginUm);

// `mask` sampled at the voxel centres of `like` (nearest voxel), or itself
// when both share a grid.
[[nodiscard]] Volume onGridOf(const Volume& mask, const Volume& like);

// The centroid of a processed layer: of the solid a surface encloses, of a
// fibre set's points, of a volume's intensity; nullopt when it is empty.
[[nodiscard]] std::optional<glm::vec3> centroidOf(const CellLayer& layer);

// Normals, Taubin smoothing, simplification and GPU order of a surface.
void finishSurface(Mesh& mesh, const Recipe& recipe);

// Centre-lines from a volume: smoothing, threshold, components, the tubeness
// gate, thinning and tracing; `name` is the layer's, for the log.
[[nodiscard]] FibreSet fibresFromVolume(const Volume& volume, const Recipe& recipe,
                                        const std::string& name);

// Length filter, up-sampling and smoothing along the centre-lines.
[[nodiscard]] FibreSet finishFibres(const FibreSet& fibres, const Recipe& recipe);

} // namespace marion::detail
