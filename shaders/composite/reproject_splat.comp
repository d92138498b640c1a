#version 450 core
// Reprojection's splat (pipeline/composite/Reprojection.h, WarpMethod::Splat):
// one invocation per source pixel, which lands on the new view's pixel its
// point projects to, or on a block of up to 3x3 pixels when the point came
// nearer. SPLAT_PASS 1 keeps, per target pixel, the nearest depth (reversed
// Z as unsigned bits: larger is nearer; background is 1, above the cleared
// 0); SPLAT_PASS 2 writes the colour of the point that won. Compute instead
// of rasterised points and triangles: on a software rasteriser the vertex
// stage is the warp's cost.

#include "reproject.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

layout(binding = 0) uniform sampler2D uColour; // RGBA8, as sent
layout(binding = 0, r32ui) uniform coherent uimage2D uNearest;
#if SPLAT_PASS == 2
layout(binding = 1, rgba8) uniform writeonly image2D uSplat;
#endif
layout(location = 15) uniform int uColourTopDown;
layout(location = 16) uniform float uPointScale; // new focal length / source's, in pixels
layout(location = 17) uniform mat4 uView;        // the new camera's

const int MAX_BLOCK = 3;

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(pixel, uColourSize))) {
        return;
    }
    vec2 here = vec2(pixel) + 0.5;
    float depth = depthAt(here);
    vec4 clip = clipOf(here, depth);
    if (!(clip.w > 0.0)) {
        return; // behind the eye
    }
    ivec2 size = imageSize(uNearest);
    vec2 at = (clip.xy / clip.w * 0.5 + 0.5) * vec2(size);
    float z = clip.z / clip.w;
    uint key = depth == 0.0 ? 1u : floatBitsToUint(clamp(z, 1.0e-30, 1.0));
    float nearer = 1.0;
    if (depth > 0.0) {
        vec4 eye = uView * (uEyeToWorld * vec4(vec3((here / vec2(uColourSize) * 2.0 - 1.0) *
                                                    uSourceTan, -1.0) * depth, 1.0));
        nearer = depth / max(-eye.z, 1.0e-6);
    }
    // Cover the pixels the point spans; a point that spans barely more than
    // one (a slight turn) takes two, or cracks open between neighbours.
    float span = uPointScale * nearer;
    int block = int(clamp(span > 1.001 ? ceil(span + 0.5) : 1.0, 1.0, float(MAX_BLOCK)));
    ivec2 first = ivec2(floor(at - 0.5 * float(block - 1)));
#if SPLAT_PASS == 2
    ivec2 stored = uColourTopDown != 0 ? ivec2(pixel.x, uColourSize.y - 1 - pixel.y) : pixel;
    vec4 colour = vec4(texelFetch(uColour, stored, 0).rgb, 1.0);
#endif
    for (int y = 0; y < block; ++y) {
        for (int x = 0; x < block; ++x) {
            ivec2 target = first + ivec2(x, y);
            if (any(lessThan(target, ivec2(0))) || any(greaterThanEqual(target, size))) {
                continue;
            }
#if SPLAT_PASS == 1
            imageAtomicMax(uNearest, target, key);
#else
            if (imageLoad(uNearest, target).r == key) {
                imageStore(uSplat, target, colour);
            }
#endif
        }
    }
}
