#version 450 core
// One camera-facing quad per run of spheres along a centre-line (paper
// §5.2's sphere impostors, drawn a few spheres per quad: SphereRuns.h). The
// quad bounds the perspective projection of every sphere of the run (a
// rectangle along the run where that is smaller than the axis-aligned box),
// and lies in a plane of constant eye depth at the nearest sphere's front
// (or just behind the near plane), so its rasterised depth is never behind
// any of their surfaces and the fragment shader can promise depth_less.
// Instanced quads rather than point sprites, whose size limit would cut
// large spheres. RUN_LENGTH (SPHERES_PER_RUN) is defined by the renderer.

const uint NO_RUN = 0xffffffffu;
const int MAX_SPHERES = RUN_LENGTH + 1; // the stride's spheres and the fibre's end

struct SphereRun { // std430, SphereRuns.h
    vec4 bound;     // centre (µm, world), radius: holds the range's centres
    uint first;     // first vertex
    uint count;     // vertices on the stride: first + i * 2^level
    uint endOffset; // the fibre's last vertex at first + endOffset; 0: none
    uint parent;
    uint fibre; // id + 1
    uint level;
    float minRadius;
    float longestSegment;
};

layout(std430, binding = 0) readonly buffer Spheres {
    vec4 spheres[]; // centre (µm, world), radius
};
layout(std430, binding = 1) readonly buffer ArcLengths {
    float arcLengths[]; // µm along the polyline
};
layout(std430, binding = 2) readonly buffer Runs {
    SphereRun runs[];
};

layout(location = 0) uniform mat4 uView;
layout(location = 1) uniform mat4 uProjection; // reversed Z
layout(location = 2) uniform vec2 uViewport;   // pixels
layout(location = 3) uniform float uNear;      // nearest eye depth drawn, µm
layout(location = 4) uniform float uFar;
layout(location = 5) uniform float uStyleRadius;
layout(location = 6) uniform int uHasRadii; // else every sphere has uStyleRadius
layout(location = 7) uniform float uLodTolerance; // px the outline may move; 0 draws every sphere
layout(location = 8) uniform float uPixelSlope;   // µm across one pixel per µm of depth
layout(location = 9) uniform uint uFirstRun;      // run of instance 0

// Per sphere slot: eye-space centre and radius, 0 for a slot left empty
// (past the run's end, or a sphere wholly outside the depth range).
flat out vec4 vSpheres[MAX_SPHERES];
flat out float vArcs[MAX_SPHERES];
flat out int vCount; // slots in use
flat out uint vFibre;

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

// Level of detail (docs/rendering.md): spheres of radius r whose centres are
// s apart leave grooves of depth r - sqrt(r^2 - s^2 / 4) ~ s^2 / 8r between
// them, so spacings up to sqrt(8 r e) keep the outline within e (the
// tolerance in pixels at that depth); never beyond r, which keeps the union
// a tube when its spheres are smaller than a pixel. Returns the coarsest
// level whose spacing, 2^level x the fibre's longest segment, that allows
// everywhere in the run's bound.
int allowedLevel(SphereRun run) {
    if (!(uLodTolerance > 0.0) || !(run.longestSegment > 0.0)) {
        return 0;
    }
    float nearest = max(-(uView * vec4(run.bound.xyz, 1.0)).z - run.bound.w, uNear);
    float r = uHasRadii != 0 ? run.minRadius : uStyleRadius;
    float allowed = min(r, sqrt(8.0 * r * uLodTolerance * uPixelSlope * nearest));
    if (!(allowed >= run.longestSegment)) {
        return 0;
    }
    // A denormal segment makes the ratio infinite, and int(inf) undefined:
    // 2^30 is past any fibre's tree.
    int level = int(log2(min(allowed / run.longestSegment, 1.0e9)));
    // log2 may round across a power of two: settle it exactly.
    if (ldexp(run.longestSegment, level) > allowed) {
        --level;
    } else if (ldexp(run.longestSegment, level + 1) <= allowed) {
        ++level;
    }
    return max(level, 0);
}

void main() {
    vec2 corner = vec2(float(gl_VertexID & 1), float(gl_VertexID >> 1)); // triangle strip
    SphereRun run = runs[uFirstRun + uint(gl_InstanceID)];
    vFibre = run.fibre;
    vCount = 0;
    for (int i = 0; i < MAX_SPHERES; ++i) {
        vSpheres[i] = vec4(0.0);
        vArcs[i] = 0.0;
    }
    const vec4 outside = vec4(0.0, 0.0, -2.0, 1.0); // a degenerate quad outside the clip volume

    // Drawn where its level is allowed and its parent's is not (SphereRuns.h).
    int level = int(run.level);
    if (level > allowedLevel(run) ||
        (run.parent != NO_RUN && level + 1 <= allowedLevel(runs[run.parent]))) {
        gl_Position = outside;
        return;
    }

    vec4 eye[MAX_SPHERES]; // eye-space centre and radius of the slots in use
    bool used[MAX_SPHERES];
    float planeDepth = 1.0e30;
    bool reachesNear = false;
    int firstUsed = -1;
    int lastUsed = -1;
    uint stride = 1u << run.level;
    for (int i = 0; i < MAX_SPHERES; ++i) {
        used[i] = false;
        eye[i] = vec4(0.0);
        uint index;
        if (uint(i) < run.count) {
            index = run.first + uint(i) * stride;
        } else if (uint(i) == run.count && run.endOffset != 0u) {
            index = run.first + run.endOffset;
        } else {
            break;
        }
        vec4 sphere = spheres[index];
        float r = uHasRadii != 0 ? sphere.w : uStyleRadius;
        vec3 c = (uView * vec4(sphere.xyz, 1.0)).xyz;
        float depth = -c.z;
        // No radius, wholly nearer than the near plane (or behind the eye),
        // or wholly beyond the far plane: left out.
        if (!(r > 0.0) || depth + r < uNear || depth - r > uFar) {
            continue;
        }
        used[i] = true;
        firstUsed = firstUsed < 0 ? i : firstUsed;
        lastUsed = i;
        eye[i] = vec4(c, r);
        vSpheres[i] = vec4(c, r);
        vArcs[i] = arcLengths[index];
        vCount = i + 1;
        // The sphere reaching past the near plane has a projection with no
        // bound (rare: only spheres at the eye).
        reachesNear = reachesNear || !(depth - r > uNear);
        // A hair in front of the sphere: the fragment depth stays behind it.
        planeDepth = min(planeDepth, max((depth - r) * 0.9999, uNear));
    }
    if (vCount == 0) {
        gl_Position = outside;
        return;
    }
    if (reachesNear) {
        planeDepth = uNear;
        vec2 ndc = mix(vec2(-1.0), vec2(1.0), corner); // the whole viewport
        vec2 slope = (ndc + vec2(uProjection[2][0], uProjection[2][1])) /
                     vec2(uProjection[0][0], uProjection[1][1]);
        gl_Position = uProjection * vec4(slope * planeDepth, -planeDepth, 1.0);
        return;
    }

    // The quad is fitted in slope space (lateral offset per unit of eye
    // depth), where a sphere's extent along any direction u across the
    // view is exact: tangentSlopes() of its centre's offset along u. The
    // screen is that space scaled by the projection, so a rectangle there
    // is a parallelogram on screen (a rectangle for square pixels).
    vec2 scale = vec2(uProjection[0][0], uProjection[1][1]);
    vec2 offset = vec2(uProjection[2][0], uProjection[2][1]);
    // Half a pixel of margin, so rounding never loses a silhouette pixel.
    vec2 margin = 1.0 / (uViewport * scale);
    vec2 lo = vec2(1.0e30);
    vec2 hi = vec2(-1.0e30);
    for (int i = 0; i < MAX_SPHERES; ++i) {
        if (used[i]) {
            float depth = -eye[i].z;
            vec2 sx = tangentSlopes(eye[i].x, depth, eye[i].w);
            vec2 sy = tangentSlopes(eye[i].y, depth, eye[i].w);
            lo = min(lo, vec2(sx.x, sy.x));
            hi = max(hi, vec2(sx.y, sy.y));
        }
    }
    lo -= margin;
    hi += margin;
    // Beyond the guard band the quad only costs clipping.
    vec2 boxLo = (clamp(scale * lo - offset, vec2(-2.0), vec2(2.0)) + offset) / scale;
    vec2 boxHi = (clamp(scale * hi - offset, vec2(-2.0), vec2(2.0)) + offset) / scale;
    vec2 slope = mix(boxLo, boxHi, corner);

    // A rectangle along the run, from its first sphere to its last, where
    // that is smaller than the box (a run across the screen's diagonal).
    vec2 along = eye[lastUsed].xy / -eye[lastUsed].z - eye[firstUsed].xy / -eye[firstUsed].z;
    float pad = max(margin.x, margin.y);
    if (dot(along, along) > 16.0 * pad * pad) {
        vec2 u = normalize(along);
        vec2 v = vec2(-u.y, u.x);
        vec2 uRange = vec2(1.0e30, -1.0e30);
        vec2 vRange = vec2(1.0e30, -1.0e30);
        for (int i = 0; i < MAX_SPHERES; ++i) {
            if (used[i]) {
                float depth = -eye[i].z;
                vec2 su = tangentSlopes(dot(eye[i].xy, u), depth, eye[i].w);
                vec2 sv = tangentSlopes(dot(eye[i].xy, v), depth, eye[i].w);
                uRange = vec2(min(uRange.x, su.x), max(uRange.y, su.y));
                vRange = vec2(min(vRange.x, sv.x), max(vRange.y, sv.y));
            }
        }
        uRange += vec2(-pad, pad);
        vRange += vec2(-pad, pad);
        vec2 size = (hi - lo) * scale; // both areas in NDC units
        float boxArea = size.x * size.y;
        // Scaling a rectangle by `scale` multiplies its area by their product.
        float area = (uRange.y - uRange.x) * (vRange.y - vRange.x) * scale.x * scale.y;
        // Corners beyond the guard band cannot be clamped without cutting
        // the rectangle: the box is used there.
        bool inside = true;
        for (int k = 0; k < 4; ++k) {
            vec2 c = u * (k % 2 == 0 ? uRange.x : uRange.y) + v * (k < 2 ? vRange.x : vRange.y);
            inside = inside && all(lessThanEqual(abs(scale * c - offset), vec2(2.0)));
        }
        if (area < boxArea && inside) {
            slope = u * mix(uRange.x, uRange.y, corner.x) + v * mix(vRange.x, vRange.y, corner.y);
        }
    }
    gl_Position = uProjection * vec4(slope * planeDepth, -planeDepth, 1.0);
}
