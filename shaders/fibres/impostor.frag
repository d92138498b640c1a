#version 450 core
// Ray-casts the sphere of one impostor quad and writes the nearest surface:
// the G-buffer texel (fibres/gbuffer.glsl: normal, linear depth, fibre id,
// arc length along the fibre), the linear depth again as the layer's depth,
// and the sphere radius (for the blur's depth tolerance). Overlapping spheres form their
// union through the reversed-Z depth test (GL_GREATER).

#include "fibres/gbuffer.glsl"
#include "fibres/ray.glsl"

// The quad is never behind the sphere (see impostor.vert), and reversed Z
// makes nearer greater: the written depth is never greater than the quad's,
// so early depth tests stay valid.
layout(depth_less) out float gl_FragDepth;

layout(location = 1) uniform mat4 uProjection;
layout(location = 2) uniform vec2 uViewport;
layout(location = 3) uniform float uNear;
layout(location = 4) uniform float uFar;

flat in vec3 vCentre;
flat in float vRadius;
flat in uint vFibre;
flat in float vArc;

layout(location = 0) out uvec4 outSurface;
layout(location = 1) out float outDepth;
layout(location = 2) out float outRadius;

void main() {
    vec4 projection =
        vec4(uProjection[0][0], uProjection[1][1], uProjection[2][0], uProjection[2][1]);
    vec3 d = normalize(eyeRay(gl_FragCoord.xy, uViewport, projection));
    // Ray-sphere intersection after Haines et al., "Precision Improvements
    // for Ray/Sphere Intersection" (Ray Tracing Gems, 2019): the centre's
    // distance from the ray is measured as the length of a vector, not as a
    // difference of large squares, so far and small spheres stay exact.
    float b = dot(vCentre, d);
    vec3 l = vCentre - b * d; // from the ray's closest point to the centre
    float h = vRadius * vRadius - dot(l, l);
    if (h < 0.0) {
        discard;
    }
    float s = sqrt(h);
    vec3 hit = (b - s) * d;
    float depth = -hit.z;
    // Nearer than the near plane (the eye inside the sphere among them) or
    // beyond the far one: clipped, as a surface would be.
    if (!(depth >= uNear && depth <= uFar)) {
        discard;
    }
    vec3 n = -l - s * d; // hit - centre, without subtracting two large vectors
    float len = length(n);
    n = len > 0.0 ? n / len : -d;
    vec4 clip = uProjection * vec4(hit, 1.0);
    gl_FragDepth = min(clip.z / clip.w, gl_FragCoord.z);
    outSurface = packFibreTexel(n, depth, vFibre, vArc);
    outDepth = depth;
    outRadius = vRadius;
}
