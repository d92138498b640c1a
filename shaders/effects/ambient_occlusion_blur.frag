#version 450 core
// The obscurance averaged over the 4x4 tile its rotation pattern repeats in,
// each tap weighted by how far its depth lies off the pixel's own surface
// (the depth the pixel's screen-space gradient predicts there), so AO neither
// leaks across a depth step nor stops blurring on a steep slope; then rgb is
// darkened by up to uStrength. Background pixels are copied. With FOG
// defined the fog follows in the same pass (fog.glsl), and with PRESENT the
// frame is presented (finish.glsl).

#include "view_depth.glsl"
#include "include/render_area.glsl"
#include "fog.glsl"
#include "composite/finish.glsl"

layout(binding = 0) uniform sampler2D uColour;     // RGBA16F premultiplied linear
// RG32F: the obscurance and the composite's linear depth (µm) of each pixel.
layout(binding = 2) uniform sampler2D uObscuranceDepth;
layout(location = 0) uniform float uStrength;      // (0, 1]
layout(location = 1) uniform float uRadius;        // µm

layout(location = 0) out vec4 outColour;

// The flatter of the forward and backward depth differences along `axis`
// (0 when neither neighbour is covered).
float depthGradient(ivec2 pixel, float depth, ivec2 axis) {
    float best = 0.0;
    float bestMagnitude = 3.0e38;
    for (int side = -1; side <= 1; side += 2) {
        ivec2 q = pixel + side * axis;
        if (!insideRenderArea(q)) {
            continue;
        }
        float neighbour = texelFetch(uObscuranceDepth, q, 0).g;
        if (isEmptyDepth(neighbour)) {
            continue;
        }
        float difference = (neighbour - depth) * float(side);
        if (abs(difference) < bestMagnitude) {
            bestMagnitude = abs(difference);
            best = difference;
        }
    }
    return best;
}

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 colour = texelFetch(uColour, pixel, 0);
    float depth = texelFetch(uObscuranceDepth, pixel, 0).g;
    outColour = finish(colour);
    if (isEmptyDepth(depth)) {
        return;
    }
    vec2 gradient = vec2(depthGradient(pixel, depth, ivec2(1, 0)),
                         depthGradient(pixel, depth, ivec2(0, 1)));
    // Off the surface by a tenth of the AO radius counts as another surface;
    // the relative floor keeps float rounding at large depths from splitting one.
    float sigma = max(0.1 * uRadius, 1.0e-5 * depth);
    float sum = 0.0;
    float weights = 0.0;
    for (int y = -2; y <= 1; ++y) {
        for (int x = -2; x <= 1; ++x) {
            ivec2 q = pixel + ivec2(x, y);
            if (!insideRenderArea(q)) {
                continue;
            }
            vec2 tap = texelFetch(uObscuranceDepth, q, 0).rg;
            float tapDepth = tap.g;
            if (isEmptyDepth(tapDepth)) {
                continue;
            }
            float t = (tapDepth - depth - dot(gradient, vec2(x, y))) / sigma;
            float weight = exp(-t * t);
            sum += weight * tap.r;
            weights += weight;
        }
    }
    float obscurance = weights > 0.0 ? sum / weights : 0.0;
    vec4 occluded = vec4(colour.rgb * (1.0 - uStrength * obscurance), colour.a);
#ifdef FOG
    occluded = applyFog(occluded, depth);
#endif
    outColour = finish(occluded);
}
