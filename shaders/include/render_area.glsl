// The frame's render area (FrameGraph::setRenderArea): the pixels its passes
// draw. Pixels outside it are never written in this frame, so a tap that
// could reach there asks insideRenderArea() first, or is clamped into it,
// where the area's border holds nothing of any layer. Set by the host
// (setRenderAreaUniform, RENDER_AREA_LOCATION in marion/gl/Fullscreen.h).

layout(location = 14) uniform ivec4 uRenderArea; // x0, y0, x1, y1; x1 and y1 excluded

bool insideRenderArea(ivec2 pixel) {
    return all(greaterThanEqual(pixel, uRenderArea.xy)) && all(lessThan(pixel, uRenderArea.zw));
}

ivec2 clampToRenderArea(ivec2 pixel) {
    return clamp(pixel, uRenderArea.xy, uRenderArea.zw - 1);
}
