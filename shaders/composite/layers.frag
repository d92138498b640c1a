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

// Every layer takes part, an empty one (alpha 0) as transparent black at
// EMPTY, which "over" leaves as it is: nothing is compacted into an array by
// a per-pixel count, whose indexing a driver running shaders as SIMD lanes
// (llvmpipe) turns into per-lane memory gathers. The layers are then sorted
// far to near on registers by odd-even transposition: compare-exchanges of
// neighbours only, each a strict comparison, so equal depths keep layer
// order and the result does not depend on the driver.
#define TAKE(i)                                \
    vec4 c##i = texelFetch(uColour##i, p, 0);  \
    float d##i = texelFetch(uDepth##i, p, 0).r; \
    d##i = c##i.a > 0.0 ? d##i : EMPTY;        \
    c##i = c##i.a > 0.0 ? c##i : vec4(0.0);

// Layer b (= a + 1) before layer a when it lies farther.
#define EXCHANGE(a, b)                \
    {                                 \
        bool farther = d##a < d##b;   \
        vec4 c = c##a;                \
        float d = d##a;               \
        c##a = farther ? c##b : c##a; \
        d##a = farther ? d##b : d##a; \
        c##b = farther ? c : c##b;    \
        d##b = farther ? d : d##b;    \
    }

#if LAYERS > 1
#define X01 EXCHANGE(0, 1)
#else
#define X01
#endif
#if LAYERS > 2
#define X12 EXCHANGE(1, 2)
#else
#define X12
#endif
#if LAYERS > 3
#define X23 EXCHANGE(2, 3)
#else
#define X23
#endif
#if LAYERS > 4
#define X34 EXCHANGE(3, 4)
#else
#define X34
#endif
#if LAYERS > 5
#define X45 EXCHANGE(4, 5)
#else
#define X45
#endif
#if LAYERS > 6
#define X56 EXCHANGE(5, 6)
#else
#define X56
#endif
#if LAYERS > 7
#define X67 EXCHANGE(6, 7)
#else
#define X67
#endif
// n rounds sort n layers; the rounds go in pairs.
#define EVEN_ROUND X01 X23 X45 X67
#define ODD_ROUND X12 X34 X56

#define BLEND(i)                                 \
    result = c##i + (1.0 - c##i.a) * result;     \
    nearest = c##i.a >= DEPTH_ALPHA ? min(nearest, d##i) : nearest;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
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
    EVEN_ROUND
    ODD_ROUND
#if LAYERS > 2
    EVEN_ROUND
    ODD_ROUND
#endif
#if LAYERS > 4
    EVEN_ROUND
    ODD_ROUND
#endif
#if LAYERS > 6
    EVEN_ROUND
    ODD_ROUND
#endif
    vec4 result = vec4(0.0);
    float nearest = EMPTY;
#if LAYERS > 0
    BLEND(0)
#endif
#if LAYERS > 1
    BLEND(1)
#endif
#if LAYERS > 2
    BLEND(2)
#endif
#if LAYERS > 3
    BLEND(3)
#endif
#if LAYERS > 4
    BLEND(4)
#endif
#if LAYERS > 5
    BLEND(5)
#endif
#if LAYERS > 6
    BLEND(6)
#endif
#if LAYERS > 7
    BLEND(7)
#endif
    outColour = result;
    outDepth = nearest;
}
