#include <marion/gl/Fullscreen.h>
#include <marion/gl/OpenGL.h>

#include <memory>

namespace marion {
namespace {
// The core profile needs a vertex array bound even when it has no attributes.
struct EmptyVertexArray final : GpuResource {
    gl::VertexArray array;
};
} // namespace

void drawFullscreenTriangle(ResourceManager& resources) {
    const auto& empty = resources.dataset<EmptyVertexArray>(
        "fullscreen/vertex-array", [] { return std::make_unique<EmptyVertexArray>(); });
    glBindVertexArray(empty.array.id());
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glBindVertexArray(0);
}

void setRenderAreaUniform(std::uint32_t program, PixelRect area) {
    glProgramUniform4i(program, RENDER_AREA_LOCATION, area.x, area.y, area.x + area.width,
                       area.y + area.height);
}

} // namespace marion
