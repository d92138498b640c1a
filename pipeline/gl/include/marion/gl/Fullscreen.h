#pragma once
// Full-screen passes: one triangle covering the viewport.

#include <marion/core/Export.h>
#include <marion/gl/RenderTarget.h>
#include <marion/gl/ResourceManager.h>

#include <cstdint>

namespace marion {

// Draws one full-screen triangle with no vertex attributes; the vertex
// shader shaders/common/fullscreen.vert makes the positions from gl_VertexID.
MARION_EXPORT void drawFullscreenTriangle(ResourceManager& resources);

// layout(location) of uRenderArea in shaders/include/render_area.glsl, which
// a pass whose taps reach beyond what it writes includes: pixels outside the
// frame's render area are never written (FrameGraph::setRenderArea).
inline constexpr int RENDER_AREA_LOCATION = 14;
// Sets uRenderArea of `program` to `area`.
MARION_EXPORT void setRenderAreaUniform(std::uint32_t program, PixelRect area);

} // namespace marion
