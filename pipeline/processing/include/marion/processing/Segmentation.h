#pragma once
// Objects of a mask (paper §3.2: one cell and one nucleus out of a field of
// view): touching objects split by a seeded watershed, and the rules that
// pick one object as a layer.

#include <marion/core/Export.h>
#include <marion/data/Manifest.h>
#include <marion/data/Volume.h>
#include <marion/processing/ConnectedComponents.h>

#include <glm/vec3.hpp>

#include <cstdint>
#include <optional>

namespace marion {

// The non-zero voxels of `mask` as regions: one per connected component of
// `seeds` (a mask of the same geometry; its components are the markers), grown
// through the mask's 6-connected voxels by priority flood (Meyer 1994): by
// decreasing distance to the mask's border (WatershedField::Distance, which
// splits touching round objects at their necks) or by increasing `intensity`
// (WatershedField::Intensity; a volume of the mask's dims). Mask components
// that no seed reaches become regions of their own, after the seeded ones.
// Labels 1..n follow the seeds' raster order. Throws DataError when a seed
// component has no voxel on the mask (naming where it lies), for dims that
// differ, or for an intensity missing with WatershedField::Intensity.
[[nodiscard]] MARION_EXPORT ComponentLabels seededWatershed(const Volume& mask, const Volume& seeds,
                                                            WatershedField field,
                                                            const Volume* intensity = nullptr);
// The same from markers already labelled (dims of the mask): instanceLabels
// of a label volume, whose touching objects stay apart.
[[nodiscard]] MARION_EXPORT ComponentLabels seededWatershed(const Volume& mask,
                                                            const ComponentLabels& markers,
                                                            WatershedField field,
                                                            const Volume* intensity = nullptr);

// The objects of an instance-label volume (Allen's *WholeIndex files) as
// regions on `like`'s grid (nearest voxel): one per distinct non-zero value,
// whether its voxels touch another object's or are not connected at all,
// numbered 1..n by increasing value.
[[nodiscard]] MARION_EXPORT ComponentLabels instanceLabels(const Volume& labels,
                                                           const Volume& like);

// The region that `mode` picks: Largest (most voxels; ties to the lower
// label), Centre (nearest the stack's centre in µm; a region holding it has
// distance 0) or Containing (the region at `pointUm`, or when that voxel is
// background or outside the stack the region nearest it). nullopt when there
// is no region. Aborts for another mode.
[[nodiscard]] MARION_EXPORT std::optional<std::uint32_t>
pickRegion(const ComponentLabels& regions, const Volume& geometry, SelectMode mode,
           glm::vec3 pointUm = glm::vec3(0.0f));

// A UInt8 mask with `geometry`'s dims and placement: 1 on the regions for
// which keep(label) is true, with a one-voxel gap of 0 wherever two kept
// regions touch (so their iso-surfaces stay apart).
[[nodiscard]] MARION_EXPORT Volume regionMask(const ComponentLabels& regions,
                                              const Volume& geometry, std::uint32_t label);
[[nodiscard]] MARION_EXPORT Volume allRegionsMask(const ComponentLabels& regions,
                                                  const Volume& geometry);

// A UInt8 mask of the voxels equal to `label` (an instance-label volume such
// as Allen's *WholeIndex files); the count of such voxels in `count`.
[[nodiscard]] MARION_EXPORT Volume labelMask(const Volume& labels, std::uint32_t label,
                                             std::size_t* count = nullptr);

} // namespace marion
