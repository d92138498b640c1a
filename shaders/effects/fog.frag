#version 450 core
// Depth fog on the composite (fog.glsl); presents the frame too when it is
// the last effect (finish.glsl).

#include "fog.glsl"
#include "composite/finish.glsl"

layout(binding = 0) uniform sampler2D uColour; // RGBA16F premultiplied linear
layout(binding = 1) uniform sampler2D uDepth;  // R32F linear µm

layout(location = 0) out vec4 outColour;

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    outColour = finish(applyFog(texelFetch(uColour, pixel, 0), texelFetch(uDepth, pixel, 0).r));
}
