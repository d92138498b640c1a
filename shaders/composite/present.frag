#version 450 core
// The composite over the background, linear to sRGB (finish.glsl, with
// PRESENT defined by the host).

#include "finish.glsl"

layout(binding = 0) uniform sampler2D uColour; // premultiplied linear

in vec2 vUv;
layout(location = 0) out vec4 outColour;

void main() {
    outColour = finish(texelFetch(uColour, ivec2(gl_FragCoord.xy), 0));
}
