#version 450 core
// Ray-casts the spheres of one impostor quad (a run of spheres of one fibre,
// impostor.vert) and writes the nearest surface: the G-buffer texel
// (fibres/gbuffer.glsl: normal, linear depth, fibre id, arc length along the
// fibre), the linear depth again as the layer's depth, and the sphere radius
// (for the blur's depth tolerance). Overlapping spheres form their union:
// within a run by the nearest hit (the first of equals), across runs through
// the reversed-Z depth test (GL_GREATER, so the first drawn of equals too).

#include "fibres/gbuffer.glsl"
#include "fibres/ray.glsl"

const int MAX_SPHERES = RUN_LENGTH + 1;

// The quad is never behind its spheres (see impostor.vert), and reversed Z
// makes nearer greater: the written depth is never greater than the quad's,
// so early depth tests stay valid.
layout(depth_less) out float gl_FragDepth;

layout(location = 1) uniform mat4 uProjection;
layout(location = 2) uniform vec2 uViewport;
layout(location = 3) uniform float uNear;
layout(location = 4) uniform float uFar;

flat in vec4 vSpheres[MAX_SPHERES]; // eye-space centre, radius (0: empty slot)
flat in float vArcs[MAX_SPHERES];
flat in int vCount;
flat in uint vFibre;

layout(location = 0) out uvec4 outSurface;
layout(location = 1) out float outDepth;
layout(location = 2) out float outRadius;

void main() {
    vec4 projection =
        vec4(uProjection[0][0], uProjection[1][1], uProjection[2][0], uProjection[2][1]);
    vec3 d = normalize(eyeRay(gl_FragCoord.xy, uViewport, projection));
    float nearest = uFar; // eye depth of the nearest hit
    float along = 0.0;    // its distance along the ray
    bool hit = false;
    vec3 normal = -d;
    float arc = 0.0;
    float radius = 0.0;
    for (int i = 0; i < MAX_SPHERES; ++i) {
        if (i >= vCount) {
            break;
        }
        vec3 centre = vSpheres[i].xyz;
        float r = vSpheres[i].w;
        // Ray-sphere intersection after Haines et al., "Precision
        // Improvements for Ray/Sphere Intersection" (Ray Tracing Gems, 2019):
        // the centre's distance from the ray is measured as the length of a
        // vector, not as a difference of large squares, so far and small
        // spheres stay exact.
        float b = dot(centre, d);
        vec3 l = centre - b * d; // from the ray's closest point to the centre
        float h = r * r - dot(l, l);
        if (!(r > 0.0) || h < 0.0) {
            continue;
        }
        float s = sqrt(h);
        float t = b - s;
        float depth = -(t * d).z;
        // Nearer than the near plane (the eye inside the sphere among them)
        // or beyond the far one: clipped, as a surface would be.
        if (!(depth >= uNear && depth <= uFar) || (hit && !(depth < nearest))) {
            continue;
        }
        hit = true;
        nearest = depth;
        along = t;
        normal = -l - s * d; // hit - centre, without subtracting two large vectors
        arc = vArcs[i];
        radius = r;
    }
    if (!hit) {
        discard;
    }
    float len = length(normal);
    normal = len > 0.0 ? normal / len : -d;
    vec3 position = along * d;
    vec4 clip = uProjection * vec4(position, 1.0);
    gl_FragDepth = min(clip.z / clip.w, gl_FragCoord.z);
    outSurface = packFibreTexel(normal, nearest, vFibre, arc);
    outDepth = nearest;
    outRadius = radius;
}
