#pragma once
// Smoothing of triangle surfaces (paper §3.2): iso-surfaces of blurred masks
// keep the voxel grid's ripples, which contour and Fresnel shading exaggerate.

#include <marion/core/Export.h>
#include <marion/data/Mesh.h>

namespace marion {

// Taubin's λ|μ smoothing (G. Taubin, "A signal processing approach to fair
// surface design", SIGGRAPH 1995): each iteration moves every vertex by λ
// times the umbrella Laplacian (mean of its neighbours minus itself), then
// by μ times it, a low-pass filter that does not shrink the surface as plain
// Laplacian smoothing does (pass-band k = 1/λ + 1/μ, 0.1 for the defaults).
// Vertices on boundary or non-manifold edges stay where they are. Recomputes
// the normals (computeVertexNormals); 0 iterations leaves the mesh as it is.
// Throws ConfigError for negative iterations or a non-finite λ or μ, and
// DataError for a mesh with an index out of range or a non-finite position.
MARION_EXPORT void taubinSmooth(Mesh& mesh, int iterations, float lambda = 0.5f, float mu = -0.53f);

} // namespace marion
