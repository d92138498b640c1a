#version 450 core
// Per-pixel depth sort of the layers, blended back to front with
// premultiplied "over" (paper §5.3). LAYERS (0..8) is defined by the host;
// layer i's colour is bound to unit 2i and its linear depth to unit 2i + 1.

#ifndef LAYERS
#define LAYERS 0
#endif

#if LAYERS > 0
layout(binding = 0) uniform sampler2D uColour0;
layout(binding = 1) uniform sampler2D uDepth0;
#endif
#if LAYERS > 1
layout(binding = 2) uniform sampler2D uColour1;
layout(binding = 3) uniform sampler2D uDepth1;
#endif
#if LAYERS > 2
layout(binding = 4) uniform sampler2D uColour2;
layout(binding = 5) uniform sampler2D uDepth2;
#endif
#if LAYERS > 3
layout(binding = 6) uniform sampler2D uColour3;
layout(binding = 7) uniform sampler2D uDepth3;
#endif
#if LAYERS > 4
layout(binding = 8) uniform sampler2D uColour4;
layout(binding = 9) uniform sampler2D uDepth4;
#endif
#if LAYERS > 5
layout(binding = 10) uniform sampler2D uColour5;
layout(binding = 11) uniform sampler2D uDepth5;
#endif
#if LAYERS > 6
layout(binding = 12) uniform sampler2D uColour6;
layout(binding = 13) uniform sampler2D uDepth6;
#endif
#if LAYERS > 7
layout(binding = 14) uniform sampler2D uColour7;
layout(binding = 15) uniform sampler2D uDepth7;
#endif

layout(location = 0) out vec4 outColour;
layout(location = 1) out float outDepth;

const float EMPTY = 1.0e30;
// Fragments at least this opaque define the composite's depth for effects.
const float DEPTH_ALPHA = 0.2;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 colour[LAYERS + 1];
    float depth[LAYERS + 1];
    int n = 0;
#define TAKE(i)                                         \
    {                                                   \
        vec4 c = texelFetch(uColour##i, p, 0);          \
        float d = texelFetch(uDepth##i, p, 0).r;        \
        if (c.a > 0.0) {                                \
            colour[n] = c;                              \
            depth[n] = d;                               \
            ++n;                                        \
        }                                               \
    }
#if LAYERS > 0
    TAKE(0)
#endif
#if LAYERS > 1
    TAKE(1)
#endif
#if LAYERS > 2
    TAKE(2)
#endif
#if LAYERS > 3
    TAKE(3)
#endif
#if LAYERS > 4
    TAKE(4)
#endif
#if LAYERS > 5
    TAKE(5)
#endif
#if LAYERS > 6
    TAKE(6)
#endif
#if LAYERS > 7
    TAKE(7)
#endif
    // Insertion sort, far to near (at most 8 fragments). Equal depths keep
    // layer order, so the result does not depend on the driver's sort.
    for (int i = 1; i < n; ++i) {
        vec4 c = colour[i];
        float d = depth[i];
        int j = i - 1;
        while (j >= 0 && depth[j] < d) {
            colour[j + 1] = colour[j];
            depth[j + 1] = depth[j];
            --j;
        }
        colour[j + 1] = c;
        depth[j + 1] = d;
    }
    vec4 result = vec4(0.0);
    float nearest = EMPTY;
    for (int i = 0; i < n; ++i) {
        result = colour[i] + (1.0 - colour[i].a) * result;
        if (colour[i].a >= DEPTH_ALPHA) {
            nearest = min(nearest, depth[i]);
        }
    }
    outColour = result;
    outDepth = nearest;
}
