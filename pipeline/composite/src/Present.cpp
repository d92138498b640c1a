#include <marion/composite/Present.h>
#include <marion/gl/Fullscreen.h>
#include <marion/gl/OpenGL.h>
#include <marion/render/LayerPasses.h>

#include <glm/gtc/type_ptr.hpp>

namespace marion {
namespace {
const ProgramDesc PRESENT{
    "common/fullscreen.vert", "composite/present.frag", "", {{"PRESENT", "1"}}};
const ProgramDesc DEPTH_OUT{"common/fullscreen.vert", "composite/depth_out.frag", "", {}};
// layout(location) of uBackground in shaders/composite/finish.glsl.
constexpr GLint BACKGROUND = 15;
} // namespace

void bindPresentTarget(const FrameGraph::Resources& resources, const PresentTarget& target,
                       std::uint32_t program) {
    resources.bindTargets({target.output});
    glProgramUniform3fv(program, BACKGROUND, 1, glm::value_ptr(target.backgroundSrgb));
    const Extent size = resources.desc(target.output).size;
    if (resources.renderArea(size) != PixelRect::of(size)) {
        // No layer shows outside the render area, so the frame there is the
        // background, which finish.glsl lays under a transparent pixel.
        const glm::vec3& b = target.backgroundSrgb;
        const GLfloat background[4] = {b.r, b.g, b.b, 1.0f};
        glDisable(GL_SCISSOR_TEST);
        glClearBufferfv(GL_COLOR, 0, background);
        glEnable(GL_SCISSOR_TEST);
    }
}

void addPresentPass(FrameGraph& graph, ResourceManager& resources, FrameResource colour,
                    const PresentTarget& target) {
    graph.addPass({"present", "", ""}, [&resources, colour, target](FrameGraph::Builder& builder) {
        builder.read(colour);
        builder.write(target.output);
        return [&resources, colour, target](const FrameGraph::Resources& r) {
            const gl::Program& program = resources.program("composite/present", PRESENT);
            bindPresentTarget(r, target, program.id());
            glDisable(GL_DEPTH_TEST);
            glDisable(GL_BLEND);
            glDisable(GL_CULL_FACE);
            glBindTextureUnit(0, r.texture(colour));
            glUseProgram(program.id());
            drawFullscreenTriangle(resources);
            glUseProgram(0);
        };
    });
}

void addDepthOutputPass(FrameGraph& graph, ResourceManager& resources, FrameResource depth,
                        FrameResource output) {
    graph.addPass({"depth-out", "", ""}, [&resources, depth, output](FrameGraph::Builder& builder) {
        builder.read(depth);
        builder.write(output);
        return [&resources, depth, output](const FrameGraph::Resources& r) {
            const gl::Program& program = resources.program("composite/depth_out", DEPTH_OUT);
            r.bindTargets({output});
            const Extent size = r.desc(output).size;
            if (r.renderArea(size) != PixelRect::of(size)) {
                // Nothing shows outside the render area.
                const GLfloat empty[4] = {EMPTY_DEPTH, 0.0f, 0.0f, 0.0f};
                glDisable(GL_SCISSOR_TEST);
                glClearBufferfv(GL_COLOR, 0, empty);
                glEnable(GL_SCISSOR_TEST);
            }
            glDisable(GL_DEPTH_TEST);
            glDisable(GL_BLEND);
            glDisable(GL_CULL_FACE);
            glBindTextureUnit(0, r.texture(depth));
            glUseProgram(program.id());
            drawFullscreenTriangle(resources);
            glUseProgram(0);
        };
    });
}

} // namespace marion
