#version 450 core
// The composite's linear depth copied out of the frame (Present.h,
// addDepthOutputPass) for the host to re-project the frame with.

layout(binding = 0) uniform sampler2D uDepth; // R32F, linear µm, EMPTY_DEPTH where empty

layout(location = 0) out float outDepth;

void main() {
    outDepth = texelFetch(uDepth, ivec2(gl_FragCoord.xy), 0).r;
}
