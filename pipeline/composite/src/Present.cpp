#include <marion/composite/Present.h>
#include <marion/core/Fullscreen.h>
#include <marion/core/OpenGL.h>

#include <glm/gtc/type_ptr.hpp>

namespace marion {
namespace {
const ProgramDesc PRESENT{"common/fullscreen.vert", "composite/present.frag", "", {}};
enum : GLint { BACKGROUND = 0 };
} // namespace

void addPresentPass(FrameGraph& graph, ResourceManager& resources, FrameResource colour,
                    FrameResource output, glm::vec3 backgroundSrgb) {
    graph.addPass({"present", "", ""}, [&resources, colour, output,
                                        backgroundSrgb](FrameGraph::Builder& builder) {
        builder.read(colour);
        builder.write(output);
        return [&resources, colour, output, backgroundSrgb](const FrameGraph::Resources& r) {
            const gl::Program& program = resources.program("composite/present", PRESENT);
            r.bindTargets({output});
            glDisable(GL_DEPTH_TEST);
            glDisable(GL_BLEND);
            glDisable(GL_CULL_FACE);
            glProgramUniform3fv(program.id(), BACKGROUND, 1, glm::value_ptr(backgroundSrgb));
            glBindTextureUnit(0, r.texture(colour));
            glUseProgram(program.id());
            drawFullscreenTriangle(resources);
            glUseProgram(0);
        };
    });
}

} // namespace marion
