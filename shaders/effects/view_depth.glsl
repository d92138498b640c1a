// The composite's linear depth (µm along the view axis) and view-space
// positions made from it and the frame's projection.

// LayerPasses.h's EMPTY_DEPTH is 1e30; anything from 1e29 up, and NaN, is
// background.
const float EMPTY_DEPTH_FROM = 1.0e29;

bool isEmptyDepth(float depth) {
    return !(depth < EMPTY_DEPTH_FROM) || !(depth > 0.0);
}

// Clip w of a view-space point at `depth`, for a projection whose w depends
// on z only: `depth` for a perspective one, 1 for an orthographic one.
float clipW(mat4 projection, float depth) {
    return projection[3][3] - projection[2][3] * depth;
}

// The view-space position of the centre of `pixel` at linear `depth`:
// inverts clip = P (x, y, -depth, 1) for x and y.
vec3 viewPosition(mat4 projection, ivec2 size, ivec2 pixel, float depth) {
    vec2 ndc = (vec2(pixel) + 0.5) / vec2(size) * 2.0 - 1.0;
    float w = clipW(projection, depth);
    float z = -depth;
    float x = (ndc.x * w - projection[2][0] * z - projection[3][0]) / projection[0][0];
    float y = (ndc.y * w - projection[2][1] * z - projection[3][1]) / projection[1][1];
    return vec3(x, y, z);
}

// How many pixels one µm of view space covers at `depth` (pixels are square).
float pixelsPerUm(mat4 projection, ivec2 size, float depth) {
    return 0.5 * float(size.y) * abs(projection[1][1]) / max(abs(clipW(projection, depth)), 1.0e-30);
}
