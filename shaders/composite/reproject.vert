#version 450 core
// Reprojection's warp (pipeline/composite/Reprojection.h): the source frame
// as a mesh over its pixels, a vertex every uGridStep pixels (the frame's
// edges included), each back-projected through its depth code and projected
// into the new view (reversed Z, far plane at infinity); the colour is
// sampled at the source position, so it is resampled smoothly. A vertex
// without depth is background and travels as a direction, at depth 0,
// behind everything. A triangle whose corners' depths differ by more than
// uTear of the nearest (an occluding edge) or mix background with geometry
// is torn: dropped, so the disocclusion it would have smeared over stays a
// hole for the fill. Drawn as 6 vertices per grid cell from gl_VertexID;
// with POINTS defined, as one point per source pixel centre instead, drawn
// first, so that the pixels along an occluding edge (whose triangles tear)
// keep their own colour: the same camera gives the frame back exactly.

layout(binding = 1) uniform sampler2D uDepthCode; // R16, bottom-up

layout(location = 0) uniform ivec2 uColourSize;
layout(location = 1) uniform ivec2 uDepthSize;
layout(location = 2) uniform int uGridStep;
layout(location = 3) uniform mat4 uEyeToWorld; // the source camera's
layout(location = 7) uniform vec2 uSourceTan;  // tan(fov / 2) x aspect, tan(fov / 2)
layout(location = 8) uniform float uSourceDistance;
layout(location = 9) uniform mat4 uViewProjection; // the new camera's
layout(location = 13) uniform float uTear;
layout(location = 14) uniform ivec2 uGrid; // vertices across and up

out vec2 vUv; // in the source frame, bottom-up

const float MIN_RATIO = 1.0e-3;
const float MAX_RATIO = 1.0e3;
const ivec2 CORNERS[6] = ivec2[6](ivec2(0, 0), ivec2(1, 0), ivec2(1, 1),
                                  ivec2(0, 0), ivec2(1, 1), ivec2(0, 1));

// Where grid vertex `v` sits in the source frame, in pixels: on the pixel
// centres inside, on the frame's edge at either end.
vec2 positionOf(ivec2 v) {
    vec2 p = vec2(v * uGridStep) + 0.5;
    p = mix(p, vec2(0.0), equal(v, ivec2(0)));
    p = mix(p, vec2(uColourSize), greaterThanEqual(v, uGrid - 1));
    return min(p, vec2(uColourSize));
}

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

void main() {
#ifdef POINTS
    ivec2 pixel = ivec2(gl_VertexID % uColourSize.x, gl_VertexID / uColourSize.x);
    vec2 here = vec2(pixel) + 0.5;
    vUv = here / vec2(uColourSize);
    float pointDepth = depthAt(here);
    vec3 ray = vec3((vUv * 2.0 - 1.0) * uSourceTan, -1.0);
    if (pointDepth == 0.0) {
        vec4 clip = uViewProjection * vec4(mat3(uEyeToWorld) * ray, 0.0);
        gl_Position = vec4(clip.xy, 0.0, clip.w);
    } else {
        gl_Position = uViewProjection * (uEyeToWorld * vec4(ray * pointDepth, 1.0));
    }
    gl_PointSize = 1.0;
    return;
#endif
    int cell = gl_VertexID / 6;
    int corner = gl_VertexID % 6;
    ivec2 base = ivec2(cell % (uGrid.x - 1), cell / (uGrid.x - 1));
    int first = corner < 3 ? 0 : 3;
    float depths[3];
    for (int i = 0; i < 3; ++i) {
        depths[i] = depthAt(positionOf(base + CORNERS[first + i]));
    }
    float nearest = min(depths[0], min(depths[1], depths[2]));
    float farthest = max(depths[0], max(depths[1], depths[2]));
    bool background = farthest == 0.0;
    bool torn = !background && (nearest == 0.0 || farthest - nearest > uTear * nearest);

    vec2 p = positionOf(base + CORNERS[corner]);
    vUv = p / vec2(uColourSize);
    if (torn) {
        gl_Position = vec4(0.0); // every corner alike: the triangle is dropped
        return;
    }
    vec3 direction = vec3((vUv * 2.0 - 1.0) * uSourceTan, -1.0);
    float depth = depths[corner - first];
    if (background) {
        vec4 clip = uViewProjection * vec4(mat3(uEyeToWorld) * direction, 0.0);
        gl_Position = vec4(clip.xy, 0.0, clip.w); // w <= 0 (behind the eye) is clipped
        return;
    }
    gl_Position = uViewProjection * (uEyeToWorld * vec4(direction * depth, 1.0));
}
