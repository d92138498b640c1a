#version 450 core
// Linear depth to 16-bit codes for reprojection (DepthCode in
// pipeline/composite/Reprojection.h): 0 where empty, else 1..65535 over
// [MIN_RATIO, MAX_RATIO] x the camera's distance to its target, in log depth.

layout(binding = 0) uniform sampler2D uDepth; // R32F, linear µm, EMPTY_DEPTH where empty
layout(location = 0) uniform float uDistance; // |eye - target| of the frame's camera

layout(location = 0) out float outCode; // R16 unsigned normalised: code / 65535

const float MIN_RATIO = 1.0e-3;
const float MAX_RATIO = 1.0e3;
const float EMPTY_ABOVE = 1.0e29; // a tenth of EMPTY_DEPTH

void main() {
    float depth = texelFetch(uDepth, ivec2(gl_FragCoord.xy), 0).r;
    // NaN fails both comparisons: empty, as no depth and infinity are.
    if (!(depth > 0.0) || !(depth < EMPTY_ABOVE) || !(uDistance > 0.0)) {
        outCode = 0.0;
        return;
    }
    float t = clamp(log(depth / (uDistance * MIN_RATIO)) / log(MAX_RATIO / MIN_RATIO), 0.0, 1.0);
    outCode = (1.0 + floor(t * 65534.0 + 0.5)) / 65535.0;
}
