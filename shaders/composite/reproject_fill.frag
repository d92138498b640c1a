#version 450 core
// Reprojection's fill (pipeline/composite/Reprojection.h): a covered pixel
// is copied; an uncovered one is counted and takes, of the first covered
// pixels in eight directions, the farthest (the smallest reversed-Z depth):
// a disocclusion uncovers what lies behind its edge. The search steps one
// pixel at a time up to uRadius, then doubles its stride (the strip a
// rotation brings in at the frame's edge can be wide), up to 512 pixels.
// Holes filled from geometry are counted apart: filled from the background,
// a hole is most likely right (a flat background shows round an edge).

layout(binding = 0) uniform sampler2D uSplat;      // RGBA8, alpha 1 where covered
#ifdef NEAREST_KEYS
// The splat's keys: reversed-Z bits, 1 for background (Reprojection.h).
layout(binding = 1) uniform usampler2D uSplatKeys;
float splatDepth(ivec2 at) {
    uint key = texelFetch(uSplatKeys, at, 0).r;
    return key <= 1u ? 0.0 : uintBitsToFloat(key);
}
#else
layout(binding = 1) uniform sampler2D uSplatDepth; // reversed Z: 0 farthest
float splatDepth(ivec2 at) {
    return texelFetch(uSplatDepth, at, 0).r;
}
#endif
layout(binding = 0, offset = 0) uniform atomic_uint uHoles;
layout(binding = 0, offset = 4) uniform atomic_uint uInvented; // filled from geometry
layout(location = 0) uniform int uRadius;

layout(location = 0) out vec4 outColour;

const ivec2 DIRECTIONS[8] = ivec2[8](ivec2(1, 0), ivec2(-1, 0), ivec2(0, 1), ivec2(0, -1),
                                     ivec2(1, 1), ivec2(-1, 1), ivec2(1, -1), ivec2(-1, -1));

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 here = texelFetch(uSplat, pixel, 0);
    if (here.a > 0.5) {
        outColour = vec4(here.rgb, 1.0);
        return;
    }
    atomicCounterIncrement(uHoles);
    ivec2 size = textureSize(uSplat, 0);
    vec3 best = vec3(0.0);
    float bestDepth = 2.0;
    for (int d = 0; d < 8; ++d) {
        for (int step = 1; step <= 512; step = step < uRadius ? step + 1 : step * 2) {
            ivec2 at = pixel + DIRECTIONS[d] * step;
            if (any(lessThan(at, ivec2(0))) || any(greaterThanEqual(at, size))) {
                break;
            }
            vec4 there = texelFetch(uSplat, at, 0);
            if (there.a > 0.5) {
                float depth = splatDepth(at);
                if (depth < bestDepth) {
                    bestDepth = depth;
                    best = there.rgb;
                }
                break;
            }
        }
    }
    if (bestDepth > 0.0 && bestDepth <= 1.0) {
        atomicCounterIncrement(uInvented);
    }
    outColour = vec4(best, 1.0);
}
