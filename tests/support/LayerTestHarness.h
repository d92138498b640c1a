#pragma once
// Renders one layer (or any chain of passes that ends in a LayerOutput)
// through a real frame graph and the present pass into an 8-bit image, so
// layer renderers and effects can be tested and goldened on their own.

#include <marion/core/Image.h>
#include <marion/gl/FrameGraph.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/LayerPasses.h>

#include <functional>
#include <string>
#include <vector>

namespace marion::test {

struct LayerRender {
    Image image;              // sRGB over the background
    std::vector<float> depth; // the layer's linear depth, row 0 at the top
    std::vector<FrameGraph::ExecutedPass> passes;
    [[nodiscard]] float depthAt(int x, int y) const {
        return depth[static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width()) +
                     static_cast<std::size_t>(x)];
    }
    [[nodiscard]] bool ran(const std::string& passName) const;
};

using AddLayer = std::function<LayerOutput(FrameGraph&, const LayerFrame&)>;

// Builds, compiles and executes a frame of `size` whose layer comes from
// `add`, under reversed Z, and reads back the presented image and the depth.
[[nodiscard]] LayerRender renderLayer(ResourceManager& resources, Extent size,
                                      const FrameView& view, const AddLayer& add,
                                      glm::vec3 backgroundSrgb = {0.105f, 0.118f, 0.149f});

// The float texels of `texture` (`channels` 4 for RGBA or 1), rows from the
// top: for a test's reading pass, with the texture's frame-graph pass done.
[[nodiscard]] std::vector<float> readTexels(std::uint32_t texture, Extent size, int channels);

// A pass that creates a texture of `desc` from CPU texels (RGBA for
// four-channel formats, one value per pixel for R32F), rows from the top.
[[nodiscard]] FrameResource addUploadPass(FrameGraph& graph, const std::string& name,
                                          const FrameTextureDesc& desc, std::vector<float> texels);

} // namespace marion::test
