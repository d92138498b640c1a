#version 450 core
// Depth of field as a scatter-as-gather over one golden-angle spiral
// (Gustafsson, "Bokeh depth of field in a single pass", 2018): the disk of
// the largest circle of confusion is covered by uSamples taps; a tap adds its
// colour only where its own circle of confusion reaches this pixel, with the
// intensity 1 / (pi c^2) its energy has when spread over that circle, so a
// sharp object never smears over its neighbours. A tap behind the pixel
// spreads at most as far as the pixel's own circle, so a blurred background
// does not cover a sharp object in front of it. Colours stay premultiplied;
// with PRESENT defined the frame is presented in the same pass (finish.glsl).

#include "view_depth.glsl"
#include "include/render_area.glsl"
#include "composite/finish.glsl"

layout(binding = 0) uniform sampler2D uColour; // RGBA16F premultiplied linear
layout(binding = 1) uniform sampler2D uDepth;  // R32F linear µm
layout(location = 0) uniform float uFocus;     // view-axis µm
layout(location = 1) uniform float uMaxCoc;    // pixels (radius)
layout(location = 2) uniform int uSamples;     // 1..64

layout(location = 0) out vec4 outColour;

const float GOLDEN_ANGLE = 2.39996323;
const float PI = 3.14159265;
// The smallest circle a pixel spreads over: itself.
const float PIXEL_RADIUS = 0.5;

// Thin lens: the circle of confusion of a point at depth d focused at F is
// A F / (F - f) |d - F| / d; everything but |d - F| / d is the scale uMaxCoc,
// reached at infinity. Background counts as infinitely far.
float circleOfConfusion(float depth) {
    if (isEmptyDepth(depth)) {
        return uMaxCoc;
    }
    return uMaxCoc * min(abs(depth - uFocus) / depth, 1.0);
}

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 centre = texelFetch(uColour, pixel, 0);
    float centreDepth = texelFetch(uDepth, pixel, 0).r;
    centreDepth = isEmptyDepth(centreDepth) ? 3.0e38 : centreDepth;
    float centreCoc = circleOfConfusion(centreDepth);

    // The centre stands for its own pixel (area 1), a tap for 1 / uSamples of
    // the largest disk (area pi uMaxCoc^2); both spread over pi c^2.
    float centreSpread = max(centreCoc, PIXEL_RADIUS);
    float centreWeight = 1.0 / (PI * centreSpread * centreSpread);
    vec4 sum = centre * centreWeight;
    float weights = centreWeight;
    float tapArea = uMaxCoc * uMaxCoc / float(uSamples);
    for (int i = 0; i < uSamples; ++i) {
        float angle = float(i) * GOLDEN_ANGLE;
        float distancePx = uMaxCoc * sqrt((float(i) + 0.5) / float(uSamples));
        ivec2 q = ivec2(floor(vec2(pixel) + 0.5 + distancePx * vec2(cos(angle), sin(angle))));
        if (!insideRenderArea(q)) {
            continue;
        }
        float tapDepth = texelFetch(uDepth, q, 0).r;
        tapDepth = isEmptyDepth(tapDepth) ? 3.0e38 : tapDepth;
        float coc = circleOfConfusion(tapDepth);
        if (tapDepth > centreDepth) {
            coc = min(coc, centreCoc);
        }
        float reach = smoothstep(distancePx - 0.5, distancePx + 0.5, coc);
        float spread = max(coc, PIXEL_RADIUS);
        float weight = reach * tapArea / (spread * spread); // pi cancels
        sum += weight * texelFetch(uColour, q, 0);
        weights += weight;
    }
    outColour = finish(sum / weights);
}
