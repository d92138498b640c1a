#pragma once
// Full-screen passes: one triangle covering the viewport.

#include <marion/core/Export.h>
#include <marion/core/ResourceManager.h>

namespace marion {

// Draws one full-screen triangle with no vertex attributes; the vertex
// shader shaders/common/fullscreen.vert makes the positions from gl_VertexID.
MARION_EXPORT void drawFullscreenTriangle(ResourceManager& resources);

} // namespace marion
