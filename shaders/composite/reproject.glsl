// What reprojection's warp and splat share (pipeline/composite/Reprojection.h):
// the source frame's depth codes decoded, and the world position (or, for
// background, direction) of a source position. Uniform locations are the
// host's (Reprojection.cpp).

layout(binding = 1) uniform sampler2D uDepthCode; // R16, bottom-up

layout(location = 0) uniform ivec2 uColourSize;
layout(location = 1) uniform ivec2 uDepthSize;
layout(location = 3) uniform mat4 uEyeToWorld; // the source camera's
layout(location = 7) uniform vec2 uSourceTan;  // tan(fov / 2) x aspect, tan(fov / 2)
layout(location = 8) uniform float uSourceDistance;
layout(location = 9) uniform mat4 uViewProjection; // the new camera's

const float MIN_RATIO = 1.0e-3;
const float MAX_RATIO = 1.0e3;

// The linear depth at source position `p` (pixels); 0: background.
float depthAt(vec2 p) {
    vec2 uv = p / vec2(uColourSize);
    ivec2 at = clamp(ivec2(uv * vec2(uDepthSize)), ivec2(0), uDepthSize - 1);
    uint code = uint(texelFetch(uDepthCode, at, 0).r * 65535.0 + 0.5);
    if (code == 0u) {
        return 0.0;
    }
    float t = float(code - 1u) / 65534.0;
    return uSourceDistance * MIN_RATIO * exp(t * log(MAX_RATIO / MIN_RATIO));
}

// The new view's clip position of source position `p` (pixels) at linear
// `depth`; background (depth 0) as a direction at depth 0, behind
// everything (w <= 0: behind the eye).
vec4 clipOf(vec2 p, float depth) {
    vec3 ray = vec3((p / vec2(uColourSize) * 2.0 - 1.0) * uSourceTan, -1.0);
    if (depth == 0.0) {
        vec4 clip = uViewProjection * vec4(mat3(uEyeToWorld) * ray, 0.0);
        return vec4(clip.xy, 0.0, clip.w);
    }
    return uViewProjection * (uEyeToWorld * vec4(ray * depth, 1.0));
}
