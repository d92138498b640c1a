#version 450 core
// One camera-facing quad per centre-line vertex, bounding the perspective
// projection of its sphere (paper §5.2). Instanced quads rather than point
// sprites, whose size limit would cut large spheres. The quad lies in a
// plane of constant eye depth at the sphere's front (or just behind the near
// plane), so its rasterised depth is never behind the sphere's surface and
// the fragment shader can promise depth_less.

layout(location = 0) in vec3 inCentre; // µm, world
layout(location = 1) in float inRadius;
layout(location = 2) in uint inFibre; // id + 1
layout(location = 3) in float inArc;  // µm along the polyline
layout(location = 4) in float inLodSpacing; // µm; see GpuFibres.h

layout(location = 0) uniform mat4 uView;
layout(location = 1) uniform mat4 uProjection; // reversed Z
layout(location = 2) uniform vec2 uViewport;   // pixels
layout(location = 3) uniform float uNear;      // nearest eye depth drawn, µm
layout(location = 4) uniform float uFar;
layout(location = 5) uniform float uStyleRadius;
layout(location = 6) uniform int uHasRadii; // else every sphere has uStyleRadius
layout(location = 7) uniform float uLodTolerance; // px the outline may move; 0 draws every sphere
layout(location = 8) uniform float uPixelSlope;   // µm across one pixel per µm of depth

flat out vec3 vCentre; // eye space
flat out float vRadius;
flat out uint vFibre;
flat out float vArc;

// The slopes (lateral offset per unit of depth) of the two tangents from the
// eye to the circle of radius `r` around (lateral, depth), depth > r. A plane
// through the eye that contains one screen axis touches the sphere exactly
// where its trace in the plane of the other axis and the view axis touches
// this circle, so the slopes bound the projection along that axis.
vec2 tangentSlopes(float lateral, float depth, float r) {
    float t = sqrt(max(lateral * lateral + depth * depth - r * r, 0.0)); // tangent length
    // Both denominators are positive: depth > r and t > |lateral|.
    return vec2((lateral * t - depth * r) / (depth * t + lateral * r),
                (lateral * t + depth * r) / (depth * t - lateral * r));
}

void main() {
    vec2 corner = vec2(float(gl_VertexID & 1), float(gl_VertexID >> 1)); // triangle strip
    float r = uHasRadii != 0 ? inRadius : uStyleRadius;
    vec3 c = (uView * vec4(inCentre, 1.0)).xyz;
    float depth = -c.z;
    vCentre = c;
    vRadius = r;
    vFibre = inFibre;
    vArc = inArc;

    // No radius, wholly nearer than the near plane (or behind the eye), or
    // wholly beyond the far plane: a degenerate quad outside the clip volume.
    if (!(r > 0.0) || depth + r < uNear || depth - r > uFar) {
        gl_Position = vec4(0.0, 0.0, -2.0, 1.0);
        return;
    }

    // Level of detail: where neighbouring spheres lie closer than needed,
    // this one is left out. Spheres of radius r whose centres are s apart
    // leave grooves of depth r - sqrt(r^2 - s^2 / 4) ~ s^2 / 8r between them,
    // so spacings up to sqrt(8 r e) keep the outline within e (the
    // tolerance in pixels at this depth); never beyond r, which keeps the
    // union a tube when its spheres are smaller than a pixel.
    if (uLodTolerance > 0.0) {
        float tolerance = uLodTolerance * uPixelSlope * depth;
        float allowed = min(r, sqrt(8.0 * r * tolerance));
        if (inLodSpacing <= allowed) {
            gl_Position = vec4(0.0, 0.0, -2.0, 1.0);
            return;
        }
    }

    vec2 scale = vec2(uProjection[0][0], uProjection[1][1]);
    vec2 offset = vec2(uProjection[2][0], uProjection[2][1]);
    vec2 lo;
    vec2 hi;
    float planeDepth;
    if (depth - r > uNear) {
        vec2 sx = tangentSlopes(c.x, depth, r);
        vec2 sy = tangentSlopes(c.y, depth, r);
        // Half a pixel of margin, so rounding never loses a silhouette pixel.
        vec2 margin = 1.0 / uViewport;
        lo = scale * vec2(sx.x, sy.x) - offset - margin;
        hi = scale * vec2(sx.y, sy.y) - offset + margin;
        // A hair in front of the sphere: the fragment depth stays behind it.
        planeDepth = max((depth - r) * 0.9999, uNear);
    } else {
        // The sphere reaches past the near plane and its projection has no
        // bound: cover the viewport (rare: only spheres at the eye).
        lo = vec2(-1.0);
        hi = vec2(1.0);
        planeDepth = uNear;
    }
    // Beyond the guard band the quad only costs clipping.
    lo = clamp(lo, vec2(-2.0), vec2(2.0));
    hi = clamp(hi, vec2(-2.0), vec2(2.0));
    vec2 ndc = mix(lo, hi, corner);
    vec2 slope = (ndc + offset) / scale;
    gl_Position = uProjection * vec4(slope * planeDepth, -planeDepth, 1.0);
}
