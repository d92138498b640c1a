// One direction of the trilateral normal blur (paper §5.2: a separable
// approximation of a 2D trilateral filter). A neighbour's normal counts with
// a spatial Gaussian x a Gaussian of its depth difference, whose sigma is a
// fraction of the sphere radius x whether it shows the same fibre x whether
// it lies near along the fibre. So the spheres of one fibre melt into a
// tube, while separate fibres, and parts of one fibre that pass behind or
// beside each other (a loop, a U-turn), keep their edges. Empty pixels
// contribute nothing.

#include "fibres/gbuffer.glsl"

layout(binding = 0) uniform usampler2D uSurface; // fibres/gbuffer.glsl
layout(binding = 1) uniform sampler2D uRadius;   // sphere radius, µm

layout(location = 0) uniform ivec2 uDirection; // (1, 0) or (0, 1)
layout(location = 1) uniform int uTaps;        // each side; 0: no blur
layout(location = 2) uniform float uSigmaPx;
layout(location = 3) uniform float uDepthTolerance; // depth sigma / sphere radius
layout(location = 4) uniform float uPixelSlope; // µm across one pixel per µm of depth

// Two surface points a lateral distance l and a depth difference dz apart
// lie on spheres whose centres are at most l + |dz| + 2r apart (triangle
// inequality); along one bending fibre the arc between those centres is a
// little longer than that chord. Arcs beyond this slack times the bound mean
// parts of the fibre that only meet on screen.
const float ARC_SLACK = 1.5;

// The blurred normal at `p`, whose texel is `centre` (a fibre pixel).
vec3 blurredNormal(ivec2 p, FibreTexel centre) {
    if (uTaps <= 0) {
        return centre.normal;
    }
    float sphereRadius = texelFetch(uRadius, p, 0).r;
    float radius = max(sphereRadius, 1.0e-12);
    float sigmaDepth = max(sphereRadius * uDepthTolerance, 1.0e-12); // squares stay normal floats
    float spatial = -0.5 / (uSigmaPx * uSigmaPx);
    float ranged = -0.5 / (sigmaDepth * sigmaDepth);
    ivec2 size = textureSize(uSurface, 0);

    vec3 sum = centre.normal;
    for (int i = 1; i <= uTaps; ++i) {
        float spatialWeight = exp(spatial * float(i * i));
        for (int side = -1; side <= 1; side += 2) {
            ivec2 q = p + uDirection * (i * side);
            if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, size))) {
                continue;
            }
            FibreTexel t = unpackFibreTexel(texelFetch(uSurface, q, 0));
            if (t.fibre != centre.fibre) {
                continue;
            }
            float dz = t.depth - centre.depth;
            float reach =
                ARC_SLACK * (float(i) * uPixelSlope * centre.depth + abs(dz) + 2.0 * radius);
            float excess = max(abs(t.arc - centre.arc) - reach, 0.0) / radius;
            float weight = spatialWeight * exp(ranged * dz * dz - 0.5 * excess * excess);
            sum += weight * t.normal;
        }
    }
    float len = length(sum);
    return len > 1.0e-6 ? sum / len : centre.normal;
}
