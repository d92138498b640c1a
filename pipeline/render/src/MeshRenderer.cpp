#include <marion/core/OpenGL.h>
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

void MeshRenderer::draw(const GpuMesh& mesh, const Camera& camera, const SurfaceMaterial& material,
                        const RenderTarget& target) {
    const gl::Program& program = mResources.program("surface/shaded", SHADED);
    const Extent size = target.size();
    const float aspect = static_cast<float>(size.width) / static_cast<float>(size.height);
    const Bounds& bounds = mesh.bounds();
    const DepthRange range = fitDepthRange(camera, bounds.centre(), bounds.radius());
    const glm::mat4 modelView = camera.view();
    const glm::mat4 mvp = camera.projection(aspect, range.nearPlane, range.farPlane) * modelView;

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
