#pragma once
// The end of a frame: the premultiplied linear colour over the background
// colour, encoded as sRGB into the frame's 8-bit output. Either a pass of its
// own, or fused into the frame's last effect pass (ScreenSpaceEffects.h).

#include <marion/core/Export.h>
#include <marion/gl/FrameGraph.h>
#include <marion/gl/ResourceManager.h>

#include <glm/vec3.hpp>

namespace marion {

// Where a frame is presented: the imported RGBA8 output, over a background
// given in sRGB.
struct PresentTarget {
    FrameResource output;
    glm::vec3 backgroundSrgb{0.0f};
};

// Adds the pass "present": reads `colour` (RGBA16F, premultiplied linear),
// writes `target.output`.
MARION_EXPORT void addPresentPass(FrameGraph& graph, ResourceManager& resources,
                                  FrameResource colour, const PresentTarget& target);

// Adds the pass "depth-out": copies the composite's linear depth `depth`
// (R32F) into the imported R32F `output`, EMPTY_DEPTH outside the frame's
// render area, so the host can re-project the frame. Added only for a frame
// whose depth is asked for.
MARION_EXPORT void addDepthOutputPass(FrameGraph& graph, ResourceManager& resources,
                                      FrameResource depth, FrameResource output);

// For a pass that presents: binds the output as its only draw target and
// sets the background of shaders/composite/finish.glsl in `program` (built
// with PRESENT defined). When the frame has a render area, the output
// outside it is cleared to the background: the pass draws only inside.
MARION_EXPORT void bindPresentTarget(const FrameGraph::Resources& resources,
                                     const PresentTarget& target, std::uint32_t program);

} // namespace marion
