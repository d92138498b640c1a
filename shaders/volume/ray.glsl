// Rays for full-screen ray casting: one per pixel from the eye, and where it
// crosses an axis-aligned box.

// The unit direction, in eye space, of the ray through normalised device
// coordinates `ndc`, from the inverse projection. The eye is the origin of
// eye space, so no point near the eye is subtracted from another (which
// loses the direction to cancellation when the near plane is 1e-4 um).
vec3 eyeRayDirection(mat4 inverseProjection, vec2 ndc) {
    // NDC z 0.5 lies between the near and far planes for both GL's [-1, 1]
    // and the reversed-Z [0, 1] convention.
    vec4 p = inverseProjection * vec4(ndc, 0.5, 1.0);
    return normalize(p.xyz / p.w);
}

// Entry and exit distances of the ray origin + t * direction through the box
// [-halfSize, halfSize] (slab method; Kay & Kajiya 1986). Empty when x > y.
vec2 intersectBox(vec3 origin, vec3 direction, vec3 halfSize) {
    // A zero component would divide to infinity and make 0 * inf = NaN on
    // the box's own planes; a tiny one keeps every product finite.
    const float TINY = 1.0e-20;
    vec3 d = vec3(abs(direction.x) < TINY ? TINY : direction.x,
                  abs(direction.y) < TINY ? TINY : direction.y,
                  abs(direction.z) < TINY ? TINY : direction.z);
    vec3 inverse = 1.0 / d;
    vec3 t0 = (-halfSize - origin) * inverse;
    vec3 t1 = (halfSize - origin) * inverse;
    vec3 entry = min(t0, t1);
    vec3 exit = max(t0, t1);
    return vec2(max(max(entry.x, entry.y), entry.z), min(min(exit.x, exit.y), exit.z));
}

// A deterministic value in [0, 1) per pixel (a 32-bit integer hash, the
// "lowbias32" finaliser by C. Wellons): it jitters ray starts without noise
// that changes from frame to frame.
float pixelHash(uvec2 pixel) {
    uint h = pixel.x * 0x8da6b343u ^ pixel.y * 0xd8163841u;
    h ^= h >> 16;
    h *= 0x7feb352du;
    h ^= h >> 15;
    h *= 0x846ca68bu;
    h ^= h >> 16;
    return float(h >> 8) * (1.0 / 16777216.0);
}
