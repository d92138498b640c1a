// The end of a pass that produces the frame's colour: with PRESENT defined
// the premultiplied linear colour is laid over the background and encoded as
// sRGB for the frame's 8-bit output, so the last effect of a frame presents
// it itself (no pass of its own); otherwise it is kept as it is for the next
// pass.

#include "include/colour.glsl"

#ifdef PRESENT
layout(location = 15) uniform vec3 uBackground; // sRGB
#endif

vec4 finish(vec4 premultipliedLinear) {
#ifdef PRESENT
    vec3 linear = premultipliedLinear.rgb + (1.0 - premultipliedLinear.a) * srgbToLinear(uBackground);
    return vec4(linearToSrgb(linear), 1.0);
#else
    return premultipliedLinear;
#endif
}
