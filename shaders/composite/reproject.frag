#version 450 core
// Reprojection's warp: the source colour where the mesh lands; alpha 1
// marks coverage for the fill.

layout(binding = 0) uniform sampler2D uColour; // RGBA8, as sent
layout(location = 15) uniform int uColourTopDown;

in vec2 vUv;
layout(location = 0) out vec4 outColour;

void main() {
    vec2 uv = uColourTopDown != 0 ? vec2(vUv.x, 1.0 - vUv.y) : vUv;
    outColour = vec4(texture(uColour, uv).rgb, 1.0);
}
