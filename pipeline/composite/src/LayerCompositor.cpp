#include <marion/composite/LayerCompositor.h>
#include <marion/core/Assert.h>
#include <marion/gl/Fullscreen.h>
#include <marion/gl/OpenGL.h>

#include <string>
#include <vector>

namespace marion {

LayerOutput LayerCompositor::addPass(FrameGraph& graph, ResourceManager& resources, Extent size,
                                     std::span<const LayerOutput> layers) {
    MARION_ASSERT(layers.size() <= MAX_LAYERS, "LayerCompositor::addPass(): too many layers");
    const std::vector<LayerOutput> inputs(layers.begin(), layers.end());
    LayerOutput composite;
    for (const LayerOutput& layer : inputs) {
        composite.footprint = unite(composite.footprint, layer.footprint);
    }
    graph.addPass({"composite", "", ""}, [&](FrameGraph::Builder& builder) {
        for (const LayerOutput& layer : inputs) {
            builder.read(layer.colour);
            builder.read(layer.depth);
        }
        composite.colour = builder.create("composite.colour", {size, TextureFormat::RGBA16F});
        composite.depth = builder.create("composite.depth", {size, TextureFormat::R32F});
        return [&resources, inputs, out = composite](const FrameGraph::Resources& r) {
            // One program per layer count: the sort network is then unrolled
            // and no sampler is read that is not bound.
            const std::string count = std::to_string(inputs.size());
            const gl::Program& program = resources.program(
                "composite/layers/" + count,
                {"common/fullscreen.vert", "composite/layers.frag", "", {{"LAYERS", count}}});
            r.bindTargets({out.colour, out.depth});
            glDisable(GL_DEPTH_TEST);
            glDisable(GL_BLEND);
            glDisable(GL_CULL_FACE);
            for (std::size_t i = 0; i < inputs.size(); ++i) {
                glBindTextureUnit(static_cast<GLuint>(2 * i), r.texture(inputs[i].colour));
                glBindTextureUnit(static_cast<GLuint>(2 * i + 1), r.texture(inputs[i].depth));
            }
            glUseProgram(program.id());
            drawFullscreenTriangle(resources);
            glUseProgram(0);
        };
    });
    return composite;
}

} // namespace marion
