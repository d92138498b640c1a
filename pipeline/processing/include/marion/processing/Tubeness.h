#pragma once
// Tube enhancement for centre-lines from a volume: a plate (a bright slice
// artefact) or a blob thresholded and thinned becomes long straight
// "fibres"; the local shape of the intensity, from its Hessian, tells them
// from tubes (Frangi et al. 1998, as MitoGraph filters mitochondria before
// thresholding).

#include <marion/core/Export.h>
#include <marion/data/Volume.h>

namespace marion {

// Frangi's vesselness of bright tubes at scale `scaleUm` (the Gaussian sigma
// of the Hessian), a Float32 volume in 0..1 with the volume's geometry: with
// eigenvalues |l1| <= |l2| <= |l3|, zero unless l2 and l3 are negative, else
// (1 - exp(-2 Ra^2)) exp(-2 Rb^2) (1 - exp(-S^2 / 2c^2)) with Ra = |l2|/|l3|
// (line against plate), Rb = |l1| / sqrt|l2 l3| (line against blob), S the
// Hessian's norm and c = 0.01 (max - min) / scale^2 of the volume:
// a line of a hundredth of the volume's contrast is strong enough, flat
// noise is not. (Frangi's c, half the largest norm, is set by the brightest
// speck: on cell06 it removed nine tenths of the real mitochondria, and
// 0.05 here three quarters.)
// Only voxels where `where` is non-zero are evaluated (the rest are 0);
// `where` may be null for every voxel. Throws DataError for a scale that is
// not finite and positive, or a `where` of other dims.
[[nodiscard]] MARION_EXPORT Volume tubeness(const Volume& volume, float scaleUm,
                                            const Volume* where = nullptr);

// The voxels of `mask` that belong to tubes: those within `reachUm` of a
// core, a mask voxel whose tubeness is at least `minimum` in a 26-connected
// group of at least `minCoreVoxels` such voxels. Junctions and a tube's rim,
// where the Hessian is not line-like, stay with their tube; a plate or blob
// away from any tube goes. A UInt8 mask.
[[nodiscard]] MARION_EXPORT Volume keepTubes(const Volume& mask, const Volume& tubeness,
                                             float minimum, float reachUm,
                                             std::size_t minCoreVoxels = 1);

} // namespace marion
