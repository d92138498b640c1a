#pragma once
// Exact Euclidean distance transforms in micrometres, for anisotropic voxels
// (Felzenszwalb & Huttenlocher 2012: one lower envelope of parabolas per
// line, axis by axis). They dilate a cell's bound by a margin and give the
// seeded watershed the distance to a mask's border.

#include <marion/core/Export.h>
#include <marion/data/Volume.h>

namespace marion {

// A Float32 volume with the mask's geometry: at every voxel, the distance in
// µm from its centre to the centre of the nearest non-zero voxel of `mask`
// (0 on the mask). Where the mask is empty every distance is +infinity.
[[nodiscard]] MARION_EXPORT Volume distanceToMask(const Volume& mask);

// The same to the nearest zero voxel: inside the mask, how far the border
// is (0 off the mask; +infinity everywhere when no voxel is zero).
[[nodiscard]] MARION_EXPORT Volume distanceToBackground(const Volume& mask);

} // namespace marion
