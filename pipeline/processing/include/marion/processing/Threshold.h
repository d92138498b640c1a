#pragma once
// Foreground masks from intensity volumes: Otsu's threshold and binarisation.

#include <marion/core/Export.h>
#include <marion/data/Volume.h>

namespace marion {

// Otsu's threshold (Otsu 1979): the value t that maximises the
// between-class variance of voxels <= t and > t, from a histogram of `bins`
// bins over the volume's value range (integer volumes with fewer distinct
// values than bins use one bin per value, which is exact). A constant volume
// returns its value (so threshold() then gives an empty mask). Throws
// DataError for bins < 2.
[[nodiscard]] MARION_EXPORT double otsuThreshold(const Volume& volume, int bins = 256);

// A UInt8 mask with the same geometry: 1 where the voxel is > `value`, else 0.
[[nodiscard]] MARION_EXPORT Volume binarize(const Volume& volume, double value);

// Number of non-zero voxels.
[[nodiscard]] MARION_EXPORT std::size_t countNonZero(const Volume& volume) noexcept;

} // namespace marion
