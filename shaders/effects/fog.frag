#version 450 core
// Exponential depth fog over the scene's depth range: f = 1 - exp(-tau t)
// with t = (depth - near) / (far - near), so f is 0 at the near plane. In
// premultiplied terms the fog replaces the covered part only:
// rgb' = rgb (1 - f) + fog alpha f. Background pixels are copied.

#include "view_depth.glsl"

layout(binding = 0) uniform sampler2D uColour; // RGBA16F premultiplied linear
layout(binding = 1) uniform sampler2D uDepth;  // R32F linear µm
layout(location = 0) uniform float uNear;      // µm
layout(location = 1) uniform float uInverseRange; // 1 / (far - near)
layout(location = 2) uniform float uOpticalDepth; // tau: at the far plane
layout(location = 3) uniform vec3 uFogColour;  // linear

layout(location = 0) out vec4 outColour;

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 colour = texelFetch(uColour, pixel, 0);
    float depth = texelFetch(uDepth, pixel, 0).r;
    outColour = colour;
    if (isEmptyDepth(depth)) {
        return;
    }
    float t = clamp((depth - uNear) * uInverseRange, 0.0, 1.0);
    float fog = 1.0 - exp(-uOpticalDepth * t);
    outColour = vec4(colour.rgb * (1.0 - fog) + uFogColour * (colour.a * fog), colour.a);
}
