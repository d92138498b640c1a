// Eye-space rays of a perspective projection, from window coordinates.
// `projection` holds the matrix's x and y scale and offset:
// (P[0][0], P[1][1], P[2][0], P[2][1]); then ndc.x = P[0][0] x / d - P[2][0]
// for a point at eye depth d.

// The direction (z = -1, not normalised) of the ray through window position
// `fragCoord` of a viewport of `viewport` pixels.
vec3 eyeRay(vec2 fragCoord, vec2 viewport, vec4 projection) {
    vec2 ndc = fragCoord / viewport * 2.0 - 1.0;
    return vec3((ndc + projection.zw) / projection.xy, -1.0);
}
