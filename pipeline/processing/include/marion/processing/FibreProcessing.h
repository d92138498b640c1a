#pragma once
// Centre-line processing: unit conversion, length filtering, up-sampling by
// arc length and Gaussian smoothing along arc length, which removes the
// staircase that voxel-traced skeletons carry (paper §5.2: the metaball
// renderer needs dense, smooth centre-lines).

#include <marion/core/Export.h>
#include <marion/data/FibreSet.h>

#include <glm/vec3.hpp>

namespace marion {

// Every point p becomes offset + p * scale (voxel indices to µm); radii are
// scaled by the mean of |scale|.
[[nodiscard]] MARION_EXPORT FibreSet transformFibres(const FibreSet& fibres, glm::vec3 scale,
                                                     glm::vec3 offset = glm::vec3(0.0f));

// The fibres at least `minLengthUm` long (one-point and zero-length fibres
// have length 0). Ids are kept.
[[nodiscard]] MARION_EXPORT FibreSet removeShortFibres(const FibreSet& fibres, float minLengthUm);

// Each fibre re-sampled at equal arc-length steps of at most `spacingUm`
// (the largest step that divides its length evenly, no more than 1.5x finer):
// both endpoints kept, duplicate points dropped, radii interpolated; a fibre
// of zero length becomes one point. Throws DataError for spacing <= 0.
[[nodiscard]] MARION_EXPORT FibreSet resampleFibres(const FibreSet& fibres, float spacingUm);

// Each fibre smoothed by a Gaussian of `sigmaUm` along its arc length.
// Endpoints stay exactly where they are, and the curve is continued past
// them by point reflection, so straight ends stay straight (no pull towards
// the interior). A closed fibre (first point == last) is smoothed
// periodically. Shrinkage is bounded: on a circle of radius R the points move
// inwards by R(1 - exp(-sigma^2 / 2R^2)) < sigma^2 / 2R. Throws DataError for
// a negative or non-finite sigma; 0 returns the fibres unchanged.
[[nodiscard]] MARION_EXPORT FibreSet smoothFibres(const FibreSet& fibres, float sigmaUm);

} // namespace marion
