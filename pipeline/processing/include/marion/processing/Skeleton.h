#pragma once
// Centre-lines of tubular organelles straight from their volumes, so
// mitochondria and microtubules need no external tool (the paper used
// MitoGraph): a mask is thinned to a one-voxel curve skeleton, and the
// skeleton's voxel graph is traced into polylines.

#include <marion/core/Export.h>
#include <marion/data/FibreSet.h>
#include <marion/data/Volume.h>

namespace marion {

// The curve skeleton of the non-zero voxels of `mask`, as a UInt8 mask:
// topology-preserving directional thinning (Lee, Kashyap & Chu 1994: six
// border directions per pass, candidates re-checked one by one), deleting
// simple points (Bertrand & Malandain 1994: one 26-component of object and one
// 6-component of background in the neighbourhood) that are not curve ends.
// Every component keeps its connectivity, holes and tunnels; a one-voxel
// component stays; an empty mask gives an empty skeleton.
[[nodiscard]] MARION_EXPORT Volume skeletonize(const Volume& mask);

struct SkeletonTraceOptions {
    // Branches that end freely and are shorter than this (µm) are spurs from
    // a rough surface and are pruned; 0 keeps every branch.
    float minSpurLengthUm = 0.0f;
};

// Polylines through the voxel centres of a skeleton (non-zero voxels), in µm
// (origin + index * voxel size). Branches run between curve ends and
// junctions (clusters of voxels with three or more neighbours, placed at their
// centroid); junctions where only two branches meet are joined through;
// closed loops start and end at the same point. Every branch of one connected
// skeleton gets the same fibre id (one organelle), ids counting from 0.
[[nodiscard]] MARION_EXPORT FibreSet traceSkeleton(const Volume& skeleton,
                                                   const SkeletonTraceOptions& options = {});

} // namespace marion
