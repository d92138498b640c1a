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

#include "reproject.glsl"

layout(location = 2) uniform int uGridStep;
layout(location = 13) uniform float uTear;
layout(location = 14) uniform ivec2 uGrid; // vertices across and up

out vec2 vUv; // in the source frame, bottom-up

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

void main() {
#ifdef POINTS
    vec2 here = vec2(gl_VertexID % uColourSize.x, gl_VertexID / uColourSize.x) + 0.5;
    vUv = here / vec2(uColourSize);
    gl_Position = clipOf(here, depthAt(here));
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
    gl_Position = clipOf(p, depths[corner - first]);
}
