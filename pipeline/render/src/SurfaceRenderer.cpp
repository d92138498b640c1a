#include <marion/gl/Fullscreen.h>
#include <marion/gl/OpenGL.h>
#include <marion/render/GpuMesh.h>
#include <marion/render/ScreenFootprint.h>
#include <marion/render/SurfaceRenderer.h>

#include <glm/gtc/type_ptr.hpp>
#include <glm/mat3x3.hpp>
#include <glm/matrix.hpp>

#include <algorithm>
#include <cmath>
#include <memory>

namespace marion {
namespace {

const ProgramDesc SURFACE{"surface/illustrated.vert", "surface/illustrated.frag", "", {}};
const ProgramDesc CONTOUR{"common/fullscreen.vert", "surface/contour.frag", "", {}};
const ProgramDesc CONTOUR_IN_PLACE{
    "common/fullscreen.vert", "surface/contour.frag", "", {{"IN_PLACE", "1"}}};

// Uniform locations of shaders/surface/illustrated.* and contour.frag.
enum SurfaceUniform : GLint {
    MVP = 0,
    MODEL_VIEW = 1,
    COLOUR = 2,
    OPACITY = 3,
    FRESNEL = 4,
    TONE = 5,
};
enum ContourUniform : GLint {
    CONTOUR_WIDTH = 0,
    CONTOUR_COLOUR = 1,
    CONTOUR_OPACITY = 2,
    HALO_WIDTH = 3,
    HALO_COLOUR = 4,
};

} // namespace

FaceCulling SurfaceRenderer::hiddenFaces(MeshWinding winding, const Bounds& bounds,
                                         const FrameView& view) noexcept {
    if (winding == MeshWinding::Unknown) {
        return FaceCulling::None;
    }
    for (int corner = 0; corner < 8; ++corner) {
        const glm::vec3 p((corner & 1) != 0 ? bounds.max.x : bounds.min.x,
                          (corner & 2) != 0 ? bounds.max.y : bounds.min.y,
                          (corner & 4) != 0 ? bounds.max.z : bounds.min.z);
        const float depth = -(view.view * glm::vec4(p, 1.0f)).z;
        if (!(depth > view.depth.nearPlane)) {
            return FaceCulling::None; // NaN included
        }
    }
    // Counter-clockwise stays counter-clockwise on screen unless the view or
    // the projection mirrors one axis.
    const bool mirrored = (glm::determinant(glm::mat3(view.view)) < 0.0f) !=
                          (view.projection[0][0] * view.projection[1][1] < 0.0f);
    const bool outward = winding == MeshWinding::Outward;
    return outward != mirrored ? FaceCulling::Back : FaceCulling::Front;
}

LayerOutput SurfaceRenderer::addPasses(FrameGraph& graph, const LayerFrame& frame,
                                       const std::string& layer, const std::string& key,
                                       const Mesh& mesh, const SurfaceStyle& style) {
    ResourceManager& resources = frame.resources;
    const GpuMesh* gpu = nullptr;
    if (mesh.triangleCount() > 0) {
        gpu = &resources.dataset<GpuMesh>("mesh/" + key,
                                          [&mesh] { return std::make_unique<GpuMesh>(mesh); });
    }
    LayerOutput surface;
    FrameResource depthBuffer;
    const FrameView view = frame.view;
    if (gpu != nullptr) {
        // The triangles, with what the contour pass reads and writes around
        // them: its Sobel taps lie round(width) pixels apart (contour.frag),
        // its halo reaches out by the halo's width.
        const int taps =
            style.contourWidthPx > 0.0f
                ? std::max(1, static_cast<int>(std::lround(std::min(style.contourWidthPx, 1.0e6f))))
                : 0;
        const int halo = style.haloWidthPx > 0.0f
                             ? static_cast<int>(std::ceil(std::min(style.haloWidthPx, 1.0e6f)))
                             : 0;
        surface.footprint = grow(screenFootprint(view, frame.size, gpu->clusterBounds()),
                                 std::max(taps, halo) + 1, frame.size);
    }
    graph.addPass({layer + ".surface", layer, ""}, [&](FrameGraph::Builder& builder) {
        surface.colour = builder.create(layer + ".colour", {frame.size, TextureFormat::RGBA16F});
        surface.depth = builder.create(layer + ".depth", {frame.size, TextureFormat::R32F});
        depthBuffer = builder.create(layer + ".z", {frame.size, TextureFormat::Depth32F});
        return [&resources, gpu, view, style, out = surface,
                z = depthBuffer](const FrameGraph::Resources& r) {
            r.bindTargets({out.colour, out.depth}, z);
            const float transparent[4] = {0.0f, 0.0f, 0.0f, 0.0f};
            const float empty[4] = {EMPTY_DEPTH, 0.0f, 0.0f, 0.0f};
            const float far = 0.0f; // reversed Z
            glDepthMask(GL_TRUE);
            glClearBufferfv(GL_COLOR, 0, transparent);
            glClearBufferfv(GL_COLOR, 1, empty);
            glClearBufferfv(GL_DEPTH, 0, &far);
            if (gpu == nullptr) {
                return;
            }
            const gl::Program& program = resources.program("surface/illustrated", SURFACE);
            const GLuint id = program.id();
            const glm::mat4 mvp = view.projection * view.view;
            glProgramUniformMatrix4fv(id, MVP, 1, GL_FALSE, glm::value_ptr(mvp));
            glProgramUniformMatrix4fv(id, MODEL_VIEW, 1, GL_FALSE, glm::value_ptr(view.view));
            glProgramUniform3fv(id, COLOUR, 1, glm::value_ptr(style.colour));
            glProgramUniform1f(id, OPACITY, style.opacity);
            glProgramUniform1f(id, FRESNEL, style.fresnel);
            glProgramUniform1f(id, TONE, style.tone);
            // Nearest surface wins, front- or back-facing, so a camera inside
            // a closed membrane still sees it; no blending within a layer.
            // Faces that can never be nearest are culled before shading.
            glEnable(GL_DEPTH_TEST);
            glDepthFunc(GL_GREATER);
            if (const FaceCulling cull = hiddenFaces(gpu->winding(), gpu->bounds(), view);
                cull != FaceCulling::None) {
                glEnable(GL_CULL_FACE);
                glFrontFace(GL_CCW);
                glCullFace(cull == FaceCulling::Back ? GL_BACK : GL_FRONT);
            } else {
                glDisable(GL_CULL_FACE);
            }
            glDisable(GL_BLEND);
            glUseProgram(id);
            gpu->draw();
            glUseProgram(0);
            glDisable(GL_CULL_FACE);
        };
    });
    if (style.contourWidthPx <= 0.0f && style.haloWidthPx <= 0.0f) {
        return surface;
    }
    const auto setContourUniforms = [style](GLuint id) {
        glProgramUniform1f(id, CONTOUR_WIDTH, style.contourWidthPx);
        glProgramUniform3fv(id, CONTOUR_COLOUR, 1, glm::value_ptr(style.contourColour));
        glProgramUniform1f(id, CONTOUR_OPACITY, style.opacity);
        glProgramUniform1f(id, HALO_WIDTH, style.haloWidthPx);
        glProgramUniform3fv(id, HALO_COLOUR, 1, glm::value_ptr(style.haloColour));
    };
    if (style.haloWidthPx <= 0.0f) {
        // Lines only: blended onto the layer's colour where they are, no copy
        // of the layer (the halo changes the depth outside it, so it copies).
        graph.addPass({layer + ".contour", layer, ""}, [&](FrameGraph::Builder& builder) {
            builder.read(surface.depth);
            builder.write(surface.colour);
            return [&resources, setContourUniforms, out = surface,
                    size = frame.size](const FrameGraph::Resources& r) {
                const gl::Program& program =
                    resources.program("surface/contour/in-place", CONTOUR_IN_PLACE);
                const GLuint id = program.id();
                setContourUniforms(id);
                setRenderAreaUniform(id, r.renderArea(size));
                r.bindTargets({out.colour});
                glDisable(GL_DEPTH_TEST);
                glEnable(GL_BLEND);
                glBlendEquation(GL_FUNC_ADD);
                glBlendFunc(GL_ONE, GL_SRC1_COLOR);
                glBindTextureUnit(1, r.texture(out.depth));
                glUseProgram(id);
                drawFullscreenTriangle(resources);
                glUseProgram(0);
                // A dual-source blend function left set makes draws into two
                // or more targets invalid, blending enabled or not.
                glBlendFunc(GL_ONE, GL_ZERO);
                glDisable(GL_BLEND);
            };
        });
        return surface;
    }
    LayerOutput outlined;
    outlined.footprint = surface.footprint;
    graph.addPass({layer + ".contour", layer, ""}, [&](FrameGraph::Builder& builder) {
        builder.read(surface.colour);
        builder.read(surface.depth);
        outlined.colour = builder.create(layer + ".outlined", {frame.size, TextureFormat::RGBA16F});
        outlined.depth =
            builder.create(layer + ".outlined-depth", {frame.size, TextureFormat::R32F});
        return [&resources, setContourUniforms, in = surface, out = outlined,
                size = frame.size](const FrameGraph::Resources& r) {
            const gl::Program& program = resources.program("surface/contour", CONTOUR);
            const GLuint id = program.id();
            setContourUniforms(id);
            setRenderAreaUniform(id, r.renderArea(size));
            r.bindTargets({out.colour, out.depth});
            glDisable(GL_DEPTH_TEST);
            glDisable(GL_BLEND);
            glBindTextureUnit(0, r.texture(in.colour));
            glBindTextureUnit(1, r.texture(in.depth));
            glUseProgram(id);
            drawFullscreenTriangle(resources);
            glUseProgram(0);
        };
    });
    return outlined;
}

} // namespace marion
