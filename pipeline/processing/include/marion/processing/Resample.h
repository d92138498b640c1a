#pragma once
// Re-sampling a volume onto another grid: anisotropic stacks (0.054 x 0.054
// x 0.29 µm) onto isotropic voxels before an iso-surface, so the surface is
// neither terraced in z nor needlessly dense in x and y.

#include <marion/core/Export.h>
#include <marion/data/Volume.h>

#include <glm/vec3.hpp>

namespace marion {

// A Float32 volume over the same physical box with voxels of `voxelSizeUm`,
// by trilinear interpolation (clamped at the borders). The grid keeps the
// first voxel's centre and covers the old extent. Interpolation does not
// low-pass: blur first when shrinking by more than about 2x. Throws
// DataError for a voxel size that is not finite and positive, or a grid above
// Volume::MAX_VOXELS.
[[nodiscard]] MARION_EXPORT Volume resampleVolume(const Volume& volume, glm::vec3 voxelSizeUm);

} // namespace marion
