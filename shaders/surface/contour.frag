#version 450 core
// Contours from a Sobel operator on the layer's linear depth (paper §3.3):
// depth steps inside the silhouette (folds, overlaps) are outlined as well as
// the silhouette itself. The gradient is taken relative to the depth, so line
// weight does not change with distance. An optional halo rings the
// silhouette outside, placed just behind the layer in depth.
//
// With IN_PLACE defined (no halo) the pass blends its lines onto the layer's
// own colour target instead of copying the layer: only pixels on a line are
// written, by dual-source blending dst' = src0 + src1 dst (GL_ONE,
// GL_SRC1_COLOR), which is the same mix as the copying pass.

layout(binding = 0) uniform sampler2D uColour; // premultiplied; not read IN_PLACE
layout(binding = 1) uniform sampler2D uDepth;  // linear, EMPTY_DEPTH outside

layout(location = 0) uniform float uWidth;      // px; 0 = no contour
layout(location = 1) uniform vec3 uContourColour;
layout(location = 2) uniform float uOpacity;    // the layer's
layout(location = 3) uniform float uHaloWidth;  // px; 0 = no halo
layout(location = 4) uniform vec3 uHaloColour;

#include "include/render_area.glsl"

#ifdef IN_PLACE
layout(location = 0, index = 0) out vec4 outColour; // the line's colour x its weight
layout(location = 0, index = 1) out vec4 outKeep;   // 1 - weight: what stays of the layer
#else
layout(location = 0) out vec4 outColour;
layout(location = 1) out float outDepth;
#endif

const float EMPTY = 1.0e29;
const int HALO_TAPS = 16;

// Taps beyond the render area read its border, which holds nothing of the
// layer (its footprint lies inside), as the frame's border did before.
float depthAt(ivec2 p) {
    return texelFetch(uDepth, clampToRenderArea(p), 0).r;
}

// 0..1: how much of a line pixel p (of depth `centre`, inside the layer) is.
float contourWeight(ivec2 p, float centre) {
    if (!(uWidth > 0.0)) {
        return 0.0;
    }
    // Sobel with taps uWidth apart; empty neighbours count as twice as far,
    // which makes the silhouette a strong edge.
    int s = max(1, int(round(uWidth)));
    float d[9];
    for (int j = -1; j <= 1; ++j) {
        for (int i = -1; i <= 1; ++i) {
            float t = depthAt(p + ivec2(i, j) * s);
            d[(j + 1) * 3 + (i + 1)] = t < EMPTY ? t : 2.0 * centre;
        }
    }
    float gx = (d[2] + 2.0 * d[5] + d[8]) - (d[0] + 2.0 * d[3] + d[6]);
    float gy = (d[6] + 2.0 * d[7] + d[8]) - (d[0] + 2.0 * d[1] + d[2]);
    float g = length(vec2(gx, gy)) / max(centre, 1e-6);
    return smoothstep(0.06, 0.2, g);
}

#ifdef IN_PLACE

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    float centre = texelFetch(uDepth, p, 0).r;
    if (!(centre < EMPTY)) {
        discard; // outside the layer
    }
    float edge = contourWeight(p, centre);
    if (!(edge > 0.0)) {
        discard; // the layer stays as it is
    }
    outColour = vec4(uContourColour * uOpacity, uOpacity) * edge;
    outKeep = vec4(1.0 - edge);
}

#else

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 colour = texelFetch(uColour, p, 0);
    float centre = depthAt(p);

    if (centre < EMPTY) {
        float edge = contourWeight(p, centre);
        outColour = mix(colour, vec4(uContourColour * uOpacity, uOpacity), edge);
        outDepth = centre;
        return;
    }
    // Outside the layer: a halo within uHaloWidth of the silhouette.
    if (uHaloWidth > 0.0) {
        float nearest = 1.0e9;
        float nearestDepth = EMPTY;
        for (int k = 0; k < HALO_TAPS; ++k) {
            float a = 6.2831853 * float(k) / float(HALO_TAPS);
            for (float r = 1.0; r <= uHaloWidth; r += 1.0) {
                float t = depthAt(p + ivec2(round(vec2(cos(a), sin(a)) * r)));
                if (t < EMPTY && r < nearest) {
                    nearest = r;
                    nearestDepth = t;
                }
            }
        }
        if (nearestDepth < EMPTY) {
            float a = uOpacity * (1.0 - smoothstep(0.0, uHaloWidth, nearest));
            outColour = vec4(uHaloColour * a, a);
            outDepth = nearestDepth * 1.0001; // just behind the layer
            return;
        }
    }
    outColour = colour;
    outDepth = centre;
}

#endif
