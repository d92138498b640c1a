#version 450 core
// Deferred illustrative shading of a fibre layer (paper §5.2, Fig. 8-9):
// from the normals, blurred vertically here first (the trilateral blur's
// second pass, fibres/blur.glsl; uTaps 0 when the layer has no blur), and the
// fibre ids, in linear colour, premultiplied by the layer's opacity where a
// fibre covers the pixel.

#include "include/lighting.glsl"
#include "fibres/blur.glsl"
#include "fibres/ray.glsl"

layout(location = 5) uniform vec3 uColour; // linear
layout(location = 6) uniform float uOpacity;
layout(location = 7) uniform vec2 uViewport;
layout(location = 8) uniform vec4 uProjection; // see fibres/ray.glsl

layout(location = 0) out vec4 outColour;

const float AMBIENT = 0.18;
const float WRAP = 0.35;       // wrapped diffuse: the shadow side keeps its form
const float RIM = 0.45;        // silhouette lift, towards a paler colour
const float HIGHLIGHT = 0.18;  // soft, broad highlight of the key light
const float HUE_SPREAD = 0.35; // radians, over all fibres

// A hash of `x` in [0, 1) (lowbias32 by C. Wellons): neighbouring ids get
// unrelated values.
float hash01(uint x) {
    x ^= x >> 16;
    x *= 0x7feb352du;
    x ^= x >> 15;
    x *= 0x846ca68bu;
    x ^= x >> 16;
    return float(x >> 8) / 16777216.0;
}

// `c` with its hue turned by `angle` about the grey axis in YIQ: luma (Y)
// is kept, so fibres differ a little in hue but not in brightness.
vec3 turnHue(vec3 c, float angle) {
    const mat3 TO_YIQ = mat3(0.299, 0.596, 0.211, 0.587, -0.274, -0.523, 0.114, -0.322, 0.312);
    const mat3 TO_RGB = mat3(1.0, 1.0, 1.0, 0.956, -0.272, -1.106, 0.621, -0.647, 1.703);
    vec3 yiq = TO_YIQ * c;
    float cs = cos(angle);
    float sn = sin(angle);
    yiq.yz = vec2(cs * yiq.y - sn * yiq.z, sn * yiq.y + cs * yiq.z);
    return TO_RGB * yiq;
}

void main() {
#ifdef FILL
    // The pixels no impostor reached (the host draws this where the
    // impostors' z-buffer is still at the far plane): no fibre. A draw rather
    // than a clear of the target, because clearing a half-float target
    // stalled the next passes on llvmpipe (bench/README.md).
    outColour = vec4(0.0);
#else
    ivec2 p = ivec2(gl_FragCoord.xy);
    uvec4 texel = texelFetch(uSurface, p, 0);
    if (texel.z == 0u) {
        outColour = vec4(0.0);
        return;
    }
    FibreTexel centre = unpackFibreTexel(texel);
    uint fibre = centre.fibre;
    vec3 v = -normalize(eyeRay(gl_FragCoord.xy, uViewport, uProjection)); // towards the eye
    vec3 n = blurredNormal(p, centre);

    vec3 albedo = max(turnHue(uColour, (hash01(fibre) - 0.5) * HUE_SPREAD), vec3(0.0));
    float key = clamp((dot(n, KEY_LIGHT) + WRAP) / (1.0 + WRAP), 0.0, 1.0);
    float fill = max(dot(n, FILL_LIGHT), 0.0) * FILL_STRENGTH;
    float rim = pow(1.0 - clamp(dot(n, v), 0.0, 1.0), 3.0) * RIM;
    float highlight = pow(max(dot(n, normalize(KEY_LIGHT + v)), 0.0), 24.0) * HIGHLIGHT;
    vec3 linear = albedo * (AMBIENT + 0.8 * key + fill) + mix(albedo, vec3(1.0), 0.5) * rim +
                  vec3(highlight);
    outColour = vec4(linear * uOpacity, uOpacity);
#endif
}
