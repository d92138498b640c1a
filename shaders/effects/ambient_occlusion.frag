#version 450 core
// Ambient obscurance from the linear depth alone (McGuire, Mara and Luebke,
// "Scalable Ambient Obscurance", HPG 2012): view positions are rebuilt from
// depth and the projection, the normal from the flatter of the two neighbour
// differences per axis, and `uSamples` taps on a golden-angle spiral over
// the screen disk that `uRadius` projects to count how far each covered tap
// rises above the pixel's tangent plane (the sine of its elevation). A tap
// counts fully up to uRadius away in view space and fades out by twice that,
// so the top of a step as high as the radius still shades the floor beside it
// (a horizon the point samples would otherwise miss) while an object far in
// front casts no halo.
// The spiral is rotated per pixel by a 4x4 ordered pattern, which the blur
// pass (4x4 too) averages away.

#include "view_depth.glsl"
#include "include/render_area.glsl"

layout(binding = 0) uniform sampler2D uDepth;   // R32F linear µm
layout(location = 0) uniform mat4 uProjection;
layout(location = 1) uniform float uRadius;      // µm of view space
layout(location = 2) uniform int uSamples;       // 1..64

// 0 open .. 1 enclosed, and the pixel's depth beside it, so each tap of the
// blur reads one texel.
layout(location = 0) out vec2 outObscuranceDepth;

const float GOLDEN_ANGLE = 2.39996323;
const float TAU = 6.28318531;
// Cosine below which a tap does not occlude: hides the rounding noise of a
// tilted plane's rebuilt positions.
const float BIAS = 0.05;
// Beside a step as high as the radius half the taps rise at about 45
// degrees (mean ~0.35); 2 makes that crease about two thirds dark.
const float SCALE = 2.0;
// The disk is kept to a quarter of the frame so a radius that projects huge
// (an eye close to the surface) does not sample only off-frame.
const float MAX_RADIUS_FRACTION = 0.25;

const int ORDERED_4X4[16] = int[16](0, 8, 2, 10, 12, 4, 14, 6, 3, 11, 1, 9, 15, 7, 13, 5);

// The smaller of the forward and backward differences along `axis` (zero
// when neither neighbour is covered), so a step beside the pixel does not
// tilt its normal.
vec3 tangent(ivec2 pixel, ivec2 size, vec3 centre, ivec2 axis) {
    vec3 best = vec3(0.0);
    float bestStep = 3.0e38;
    for (int side = -1; side <= 1; side += 2) {
        ivec2 q = pixel + side * axis;
        if (!insideRenderArea(q)) {
            continue;
        }
        float depth = texelFetch(uDepth, q, 0).r;
        if (isEmptyDepth(depth)) {
            continue;
        }
        vec3 difference = (viewPosition(uProjection, size, q, depth) - centre) * float(side);
        if (abs(difference.z) < bestStep) {
            bestStep = abs(difference.z);
            best = difference;
        }
    }
    return best;
}

void main() {
    ivec2 size = textureSize(uDepth, 0);
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    float depth = texelFetch(uDepth, pixel, 0).r;
    outObscuranceDepth = vec2(0.0, depth);
    if (isEmptyDepth(depth)) {
        return;
    }
    vec3 centre = viewPosition(uProjection, size, pixel, depth);
    vec3 toEye = uProjection[2][3] != 0.0 ? normalize(-centre) : vec3(0.0, 0.0, 1.0);
    vec3 normal = cross(tangent(pixel, size, centre, ivec2(1, 0)),
                        tangent(pixel, size, centre, ivec2(0, 1)));
    float normalLength = length(normal);
    normal = normalLength > 0.0 && !isinf(normalLength) ? normal / normalLength : toEye;
    if (dot(normal, toEye) < 0.0) {
        normal = -normal;
    }

    float radiusPx = min(uRadius * pixelsPerUm(uProjection, size, depth),
                         MAX_RADIUS_FRACTION * float(max(size.x, size.y)));
    if (!(radiusPx >= 1.0)) {
        return;
    }
    float radius2 = uRadius * uRadius;
    float rotation = (float(ORDERED_4X4[(pixel.y & 3) * 4 + (pixel.x & 3)]) + 0.5) / 16.0 * TAU;
    float sum = 0.0;
    for (int i = 0; i < uSamples; ++i) {
        float angle = float(i) * GOLDEN_ANGLE + rotation;
        float distancePx = radiusPx * sqrt((float(i) + 0.5) / float(uSamples));
        ivec2 q = ivec2(floor(vec2(pixel) + 0.5 + distancePx * vec2(cos(angle), sin(angle))));
        if (!insideRenderArea(q) || q == pixel) {
            continue;
        }
        float tapDepth = texelFetch(uDepth, q, 0).r;
        if (isEmptyDepth(tapDepth)) {
            continue;
        }
        vec3 v = viewPosition(uProjection, size, q, tapDepth) - centre;
        float vv = dot(v, v);
        if (!(vv > 0.0 && vv < 4.0 * radius2)) {
            continue;
        }
        float distance = sqrt(vv);
        float falloff = clamp(2.0 - distance / uRadius, 0.0, 1.0);
        sum += falloff * max(dot(v, normal) / distance - BIAS, 0.0) / (1.0 - BIAS);
    }
    outObscuranceDepth = vec2(clamp(SCALE * sum / float(uSamples), 0.0, 1.0), depth);
}
