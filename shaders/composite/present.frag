#version 450 core
// The composite over the background, linear to sRGB.

#include "include/colour.glsl"

layout(binding = 0) uniform sampler2D uColour; // premultiplied linear
layout(location = 0) uniform vec3 uBackground;  // sRGB

in vec2 vUv;
layout(location = 0) out vec4 outColour;

void main() {
    vec4 c = texelFetch(uColour, ivec2(gl_FragCoord.xy), 0);
    vec3 linear = c.rgb + (1.0 - c.a) * srgbToLinear(uBackground);
    outColour = vec4(linearToSrgb(linear), 1.0);
}
