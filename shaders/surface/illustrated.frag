#version 450 core
// Fresnel-shaded illustrative surface (paper §3.3): opacity grows towards the
// silhouette, so an enclosing membrane shows what it holds; an optional
// warm/cool tone (Gooch et al. 1998) gives the less synthetic look of the
// paper's nucleus. Output: premultiplied linear colour and linear depth.

#include "include/lighting.glsl"

layout(location = 2) uniform vec3 uColour; // linear
layout(location = 3) uniform float uOpacity;
layout(location = 4) uniform float uFresnel; // exponent; 0 = no Fresnel
layout(location = 5) uniform float uTone;    // 0..1

in vec3 vEyePosition;
in vec3 vEyeNormal;

layout(location = 0) out vec4 outColour;
layout(location = 1) out float outDepth;

// The clearest part of a Fresnel surface keeps this much of its opacity.
const float FRESNEL_FLOOR = 0.05;

void main() {
    vec3 n = normalize(vEyeNormal);
    n = dot(n, normalize(-vEyePosition)) < 0.0 ? -n : n; // the side that faces the eye
    vec3 v = normalize(-vEyePosition);
    float facing = clamp(dot(n, v), 0.0, 1.0);

    vec3 lit = shadeBlinnPhong(uColour, n, v, 0.18, 0.25, 32.0);
    // Gooch tone: cool where the key light does not reach, warm where it does.
    float key = 0.5 + 0.5 * dot(n, KEY_LIGHT);
    vec3 cool = vec3(0.01, 0.02, 0.12) + 0.25 * uColour;
    vec3 warm = vec3(0.16, 0.12, 0.02) + 0.80 * uColour;
    vec3 toned = mix(cool, warm, key) + vec3(pow(1.0 - facing, 3.0) * 0.12);
    vec3 colour = mix(lit, toned, uTone);

    float rim = uFresnel > 0.0 ? mix(FRESNEL_FLOOR, 1.0, pow(1.0 - facing, uFresnel)) : 1.0;
    float alpha = clamp(uOpacity * rim, 0.0, 1.0);
    outColour = vec4(colour * alpha, alpha);
    outDepth = -vEyePosition.z;
}
