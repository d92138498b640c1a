// The fibre layer's G-buffer texel (RGBA32UI), so that the blur reads one
// texel per tap instead of four textures: x the eye-space normal,
// octahedron-encoded in two snorm16 (Cigolle et al., "A Survey of Efficient
// Representations for Independent Unit Vectors", JCGT 2014; error below
// 1e-4 rad); y the linear depth (µm) and w the arc length along the fibre
// (µm) as float bits; z the fibre id + 1, 0 where no fibre covers the pixel.

struct FibreTexel {
    vec3 normal; // unit length
    float depth;
    uint fibre;
    float arc;
};

vec2 signNotZero(vec2 v) {
    return vec2(v.x >= 0.0 ? 1.0 : -1.0, v.y >= 0.0 ? 1.0 : -1.0);
}

// `n` of unit length onto the octahedron unfolded into [-1, 1]^2.
vec2 octahedronEncode(vec3 n) {
    vec2 p = n.xy / (abs(n.x) + abs(n.y) + abs(n.z));
    return n.z < 0.0 ? (1.0 - abs(p.yx)) * signNotZero(p) : p;
}

vec3 octahedronDecode(vec2 e) {
    vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    if (n.z < 0.0) {
        n.xy = (1.0 - abs(n.yx)) * signNotZero(n.xy);
    }
    return normalize(n);
}

uvec4 packFibreTexel(vec3 normal, float depth, uint fibre, float arc) {
    return uvec4(packSnorm2x16(octahedronEncode(normal)), floatBitsToUint(depth), fibre,
                 floatBitsToUint(arc));
}

FibreTexel unpackFibreTexel(uvec4 t) {
    return FibreTexel(octahedronDecode(unpackSnorm2x16(t.x)), uintBitsToFloat(t.y), t.z,
                      uintBitsToFloat(t.w));
}
