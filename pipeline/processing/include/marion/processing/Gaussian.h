#pragma once
// Separable 3D Gaussian smoothing with sigma in micrometres per axis, so
// anisotropic voxels (0.054 x 0.054 x 0.29 µm in the Allen data) blur the
// same physical distance in every direction (paper §3.2: smoothing before
// iso-surfaces and skeletons).

#include <marion/core/Export.h>
#include <marion/data/Volume.h>

#include <glm/vec3.hpp>

namespace marion {

struct GaussianOptions {
    // Kernel half-width in sigmas. bench/ (BM_Gaussian): 4 instead of 3 costs
    // 5-14 % more time and cuts the worst error 30-100x (27 -> 0.5 of
    // 65535), so 4 it is.
    double truncate = 4.0;
};

// A Float32 copy of `volume` convolved with a Gaussian of `sigmaUm` per axis.
// At the borders the kernel is cut to the voxels that exist and renormalised,
// so a constant volume stays constant and edges do not darken. An axis with
// sigma below 0.01 voxel is left untouched; a kernel wider than the volume is
// cut to it (a huge sigma converges to the mean along that axis). Throws
// DataError for a negative or non-finite sigma or truncate <= 0.
[[nodiscard]] MARION_EXPORT Volume gaussianBlur(const Volume& volume, glm::vec3 sigmaUm,
                                                const GaussianOptions& options = {});

} // namespace marion
