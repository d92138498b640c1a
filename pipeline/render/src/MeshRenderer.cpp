#include <marion/gl/OpenGL.h>
#include <marion/render/MeshRenderer.h>

#include <glm/gtc/type_ptr.hpp>

namespace marion {
namespace {

// Uniform locations fixed by layout(location) in shaders/surface/shaded.*.
enum Uniform : GLint {
    MODEL_VIEW_PROJECTION = 0,
    MODEL_VIEW = 1,
    BASE_COLOUR = 2,
    AMBIENT = 3,
    SPECULAR = 4,
    SHININESS = 5,
};

const ProgramDesc SHADED{"surface/shaded.vert", "surface/shaded.frag", "", {}};

} // namespace

MeshRenderer::MeshRenderer(ResourceManager& resources)
    : mResources(resources) {}

void MeshRenderer::draw(const GpuMesh& mesh, const FrameView& frame,
                        const SurfaceMaterial& material, const RenderTarget& target) {
    const gl::Program& program = mResources.program("surface/shaded", SHADED);
    const glm::mat4 modelView = frame.view; // meshes are in world (cell) coordinates
    const glm::mat4 mvp = frame.projection * modelView;

    const GLuint id = program.id();
    glProgramUniformMatrix4fv(id, MODEL_VIEW_PROJECTION, 1, GL_FALSE, glm::value_ptr(mvp));
    glProgramUniformMatrix4fv(id, MODEL_VIEW, 1, GL_FALSE, glm::value_ptr(modelView));
    glProgramUniform3fv(id, BASE_COLOUR, 1, glm::value_ptr(material.baseColour));
    glProgramUniform1f(id, AMBIENT, material.ambient);
    glProgramUniform1f(id, SPECULAR, material.specular);
    glProgramUniform1f(id, SHININESS, material.shininess);

    target.bindForDrawing();
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LESS);
    glDepthMask(GL_TRUE);
    glEnable(GL_CULL_FACE);
    glCullFace(GL_BACK);
    glFrontFace(GL_CCW);
    glDisable(GL_BLEND);
    glUseProgram(id);
    mesh.draw();
    glUseProgram(0);
}

} // namespace marion
