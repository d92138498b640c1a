#include "LayerTestHarness.h"

#include <marion/composite/Present.h>
#include <marion/gl/GlFrameGraphBackend.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ReversedZ.h>

#include <algorithm>

namespace marion::test {

bool LayerRender::ran(const std::string& passName) const {
    return std::any_of(passes.begin(), passes.end(), [&](const FrameGraph::ExecutedPass& pass) {
        return pass.info.name == passName;
    });
}

LayerRender renderLayer(ResourceManager& resources, Extent size, const FrameView& view,
                        const AddLayer& add, glm::vec3 backgroundSrgb) {
    resources.setOutputSize(size);
    const RenderTarget& target =
        resources.renderTarget("test/layer-output", {{TextureFormat::RGBA8}, std::nullopt, 1.0f});
    FrameGraph graph;
    const LayerFrame frame{view, size, resources};
    const LayerOutput layer = add(graph, frame);
    const FrameResource output =
        graph.importTexture("output", {size, TextureFormat::RGBA8}, target.colour(0).id());
    addPresentPass(graph, resources, layer.colour, {output, backgroundSrgb});

    LayerRender result;
    graph.addPass({"test.read-depth", "", ""}, [&](FrameGraph::Builder& builder) {
        builder.read(layer.depth);
        builder.sideEffect();
        return [&result, depth = layer.depth, size](const FrameGraph::Resources& r) {
            result.depth = readTexels(r.texture(depth), size, 1);
        };
    });
    graph.compile();
    GlFrameGraphBackend backend;
    {
        const ReversedZScope reversed;
        graph.execute(backend);
    }
    result.image = readColour(target);
    result.passes = graph.executedPasses(backend);
    return result;
}

std::vector<float> readTexels(std::uint32_t texture, Extent size, int channels) {
    const auto row = static_cast<std::size_t>(size.width) * static_cast<std::size_t>(channels);
    std::vector<float> bottomUp(row * static_cast<std::size_t>(size.height));
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    glGetTextureImage(texture, 0, channels == 1 ? GL_RED : GL_RGBA, GL_FLOAT,
                      static_cast<GLsizei>(bottomUp.size() * sizeof(float)), bottomUp.data());
    std::vector<float> topDown(bottomUp.size());
    for (int y = 0; y < size.height; ++y) {
        std::copy_n(bottomUp.data() + static_cast<std::size_t>(size.height - 1 - y) * row, row,
                    topDown.data() + static_cast<std::size_t>(y) * row);
    }
    return topDown;
}

FrameResource addUploadPass(FrameGraph& graph, const std::string& name,
                            const FrameTextureDesc& desc, std::vector<float> texels) {
    FrameResource made;
    graph.addPass({name, "", ""}, [&made, name, desc,
                                   texels = std::move(texels)](FrameGraph::Builder& builder) {
        made = builder.create(name, desc);
        return [made, desc, texels](const FrameGraph::Resources& r) {
            const bool single = desc.format == TextureFormat::R32F;
            const auto rowFloats = static_cast<std::size_t>(desc.size.width) * (single ? 1u : 4u);
            std::vector<float> bottomUp(texels.size());
            for (int y = 0; y < desc.size.height; ++y) {
                std::copy_n(texels.data() + static_cast<std::size_t>(y) * rowFloats, rowFloats,
                            bottomUp.data() +
                                static_cast<std::size_t>(desc.size.height - 1 - y) * rowFloats);
            }
            glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
            glTextureSubImage2D(r.texture(made), 0, 0, 0, desc.size.width, desc.size.height,
                                single ? GL_RED : GL_RGBA, GL_FLOAT, bottomUp.data());
        };
    });
    return made;
}

} // namespace marion::test
