#version 450 core
// Ray cast of a volume layer (paper section 3.3, the "original data" view):
// front to back emission and absorption through the volume's box,
// gradient-free (confocal noise makes gradients useless) with a depth cue;
// the layer depth is where the accumulated opacity first crosses the surface
// threshold, so the compositor sorts the volume like a surface (section 3.4).
// MAX_STEPS comes from VolumeRenderer. Distances are in um.

#include "ray.glsl"
#include "transfer.glsl"

// Accumulated opacity after which the rest of a ray cannot show.
const float EARLY_TERMINATION = 0.99;
// How much the far side of the box is darkened against the near side.
const float DEPTH_CUE_STRENGTH = 0.5;
const float EMPTY_DEPTH = 1.0e30; // LayerPasses.h

layout(binding = 0) uniform sampler3D uVolume; // normalised intensity, trilinear

layout(location = 0) uniform mat4 uInverseProjection;
layout(location = 4) uniform mat3 uEyeToWorld;   // rotation only
layout(location = 7) uniform vec3 uEyeInBox;     // um, from the box centre
layout(location = 8) uniform vec3 uBoxHalfSize;  // um
layout(location = 9) uniform vec2 uViewport;     // pixels
layout(location = 10) uniform vec2 uDepthRange;  // near, far planes (um)
layout(location = 11) uniform vec2 uStep;        // step (um), 1 / opacity reference length (1/um)
layout(location = 12) uniform vec2 uWindow;      // level - window / 2, 1 / window
layout(location = 13) uniform vec3 uColour;      // linear RGB
layout(location = 14) uniform float uOpacity;    // of one reference length at t = 1
layout(location = 15) uniform float uSurfaceThreshold;
layout(location = 16) uniform vec2 uDepthCue;    // the box's nearest depth, 1 / its depth span

layout(location = 0) out vec4 outColour; // premultiplied
layout(location = 1) out float outDepth; // linear, um

void main() {
    outColour = vec4(0.0);
    outDepth = EMPTY_DEPTH;

    vec2 ndc = gl_FragCoord.xy / uViewport * 2.0 - 1.0;
    vec3 eyeDirection = eyeRayDirection(uInverseProjection, ndc);
    // Linear depth per unit of distance along this ray.
    float depthPerDistance = max(-eyeDirection.z, 1.0e-6);
    vec3 direction = uEyeToWorld * eyeDirection;

    vec2 span = intersectBox(uEyeInBox, direction, uBoxHalfSize);
    // The eye may be inside the box; nothing nearer than the near plane or
    // beyond the far one is drawn, as for surfaces.
    float tStart = max(span.x, uDepthRange.x / depthPerDistance);
    float tEnd = min(span.y, uDepthRange.y / depthPerDistance);
    if (!(tEnd > tStart)) {
        return;
    }

    float rayLength = tEnd - tStart;
    float stepUm = max(uStep.x, rayLength / float(MAX_STEPS));
    int count = min(int(ceil(rayLength / stepUm)), MAX_STEPS);
    float stepRatio = stepUm * uStep.y;
    vec3 toTexture = 0.5 / uBoxHalfSize;
    float jitter = pixelHash(uvec2(gl_FragCoord.xy));

    vec4 accumulated = vec4(0.0);
    for (int i = 0; i < count; ++i) {
        float t = tStart + (float(i) + jitter) * stepUm;
        if (t > tEnd) {
            break;
        }
        vec3 position = uEyeInBox + t * direction;
        float value = texture(uVolume, position * toTexture + 0.5).r;
        float w = windowed(value, uWindow);
        if (w <= 0.0) {
            continue;
        }
        float a = stepOpacity(uOpacity * w, stepRatio);
        float depth = t * depthPerDistance;
        float cue = 1.0 - DEPTH_CUE_STRENGTH * clamp((depth - uDepthCue.x) * uDepthCue.y, 0.0, 1.0);
        float transmittance = 1.0 - accumulated.a;
        accumulated.rgb += transmittance * a * cue * rampColour(uColour, w);
        accumulated.a += transmittance * a;
        if (outDepth == EMPTY_DEPTH && accumulated.a >= uSurfaceThreshold) {
            outDepth = depth;
        }
        if (accumulated.a >= EARLY_TERMINATION) {
            break;
        }
    }
    outColour = accumulated;
}
