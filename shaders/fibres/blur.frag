#version 450 core
// The horizontal pass of the trilateral normal blur (fibres/blur.glsl): the
// G-buffer again, with the normal blurred along x. The vertical pass runs
// in fibres/shading.frag, which shades its result at once.

#include "fibres/blur.glsl"

layout(location = 0) out uvec4 outSurface;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    uvec4 texel = texelFetch(uSurface, p, 0);
    if (texel.z == 0u) {
        outSurface = uvec4(0u);
        return;
    }
    FibreTexel centre = unpackFibreTexel(texel);
    outSurface = packFibreTexel(blurredNormal(p, centre), centre.depth, centre.fibre, centre.arc);
}
