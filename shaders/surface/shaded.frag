#version 450 core
// Opaque shaded surface, written sRGB-encoded.

#include "include/colour.glsl"
#include "include/lighting.glsl"

layout(location = 2) uniform vec3 uBaseColour; // linear
layout(location = 3) uniform float uAmbient;
layout(location = 4) uniform float uSpecular;
layout(location = 5) uniform float uShininess;

in vec3 vEyePosition;
in vec3 vEyeNormal;

layout(location = 0) out vec4 outColour;

void main() {
    vec3 n = normalize(vEyeNormal);
    vec3 v = normalize(-vEyePosition);
    vec3 linear = shadeBlinnPhong(uBaseColour, n, v, uAmbient, uSpecular, uShininess);
    outColour = vec4(linearToSrgb(linear), 1.0);
}
