// Exponential depth fog over the scene's depth range: f = 1 - exp(-tau t)
// with t = (depth - near) / (far - near), so f is 0 at the near plane. In
// premultiplied terms the fog replaces the covered part only:
// rgb' = rgb (1 - f) + fog alpha f. Background pixels stay as they are.
// Used by fog.frag and, fused, by the ambient occlusion's blur.

#include "view_depth.glsl"

layout(location = 10) uniform float uFogNear;         // µm
layout(location = 11) uniform float uFogInverseRange; // 1 / (far - near)
layout(location = 12) uniform float uFogOpticalDepth; // tau: at the far plane
layout(location = 13) uniform vec3 uFogColour;        // linear

vec4 applyFog(vec4 colour, float depth) {
    if (isEmptyDepth(depth)) {
        return colour;
    }
    float t = clamp((depth - uFogNear) * uFogInverseRange, 0.0, 1.0);
    float fog = 1.0 - exp(-uFogOpticalDepth * t);
    return vec4(colour.rgb * (1.0 - fog) + uFogColour * (colour.a * fog), colour.a);
}
