#pragma once
// The last pass of a frame: the premultiplied linear composite over the
// background colour, encoded as sRGB into the frame's 8-bit output.

#include <marion/core/Export.h>
#include <marion/core/FrameGraph.h>
#include <marion/core/ResourceManager.h>

#include <glm/vec3.hpp>

namespace marion {

// Adds the pass "present": reads `colour` (RGBA16F, premultiplied linear),
// writes the imported RGBA8 `output`. `backgroundSrgb` is sRGB-encoded.
MARION_EXPORT void addPresentPass(FrameGraph& graph, ResourceManager& resources,
                                  FrameResource colour, FrameResource output,
                                  glm::vec3 backgroundSrgb);

} // namespace marion
