#pragma once
// Iso-surfaces of volumes (paper §3.2): the membrane and nucleus arrive as
// masks or intensity volumes, are blurred elsewhere, and become closed
// triangle meshes here, to be smoothed, simplified and shaded.

#include <marion/core/Export.h>
#include <marion/data/Mesh.h>
#include <marion/data/Volume.h>

namespace marion {

// The surface where `volume` crosses `isoValue`, in µm (voxel (i,j,k) sits at
// origin + (i,j,k) * voxelSize), enclosing the voxels >= isoValue; triangles
// counter-clockwise seen from outside (the side < isoValue), vertices shared
// between triangles, unit normals pointing outwards. Voxels outside the
// volume count as below the iso-value (they take the value iso - (max - iso),
// so a border voxel at the maximum ends half a voxel out, at its own face),
// and the surface is closed (watertight, 2-manifold) for every input. A
// voxel equal to isoValue is inside and gets vertices on its centre.
// A constant volume has no iso-surface: it gives an empty mesh, as does a
// volume with no voxel >= isoValue.
// Throws ConfigError for a non-finite isoValue, DataError for a non-finite
// voxel or origin, or a surface of 2^32 vertices or more.
[[nodiscard]] MARION_EXPORT Mesh extractIsoSurface(const Volume& volume, float isoValue);

} // namespace marion
