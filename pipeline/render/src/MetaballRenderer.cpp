#include <marion/core/Assert.h>
#include <marion/gl/Fullscreen.h>
#include <marion/gl/OpenGL.h>
#include <marion/render/GpuFibres.h>
#include <marion/render/MetaballRenderer.h>
#include <marion/render/ScreenFootprint.h>
#include <marion/render/SphereRuns.h>

#include <glm/gtc/type_ptr.hpp>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

namespace marion {
namespace {

const ProgramDesc IMPOSTORS{"fibres/impostor.vert",
                            "fibres/impostor.frag",
                            "",
                            {{"RUN_LENGTH", std::to_string(SPHERES_PER_RUN)}}};
const ProgramDesc BLUR{"common/fullscreen.vert", "fibres/blur.frag", "", {}};
const ProgramDesc SHADING{"common/fullscreen.vert", "fibres/shading.frag", "", {}};
const ProgramDesc SHADING_FILL{
    "common/fullscreen.vert", "fibres/shading.frag", "", {{"FILL", "1"}}};

// Uniform locations fixed by layout(location) in shaders/fibres/.
enum ImpostorUniform : GLint {
    IMPOSTOR_VIEW = 0,
    IMPOSTOR_PROJECTION = 1,
    IMPOSTOR_VIEWPORT = 2,
    IMPOSTOR_NEAR = 3,
    IMPOSTOR_FAR = 4,
    IMPOSTOR_STYLE_RADIUS = 5,
    IMPOSTOR_HAS_RADII = 6,
    IMPOSTOR_LOD_TOLERANCE = 7,
    IMPOSTOR_PIXEL_SLOPE = 8,
    IMPOSTOR_FIRST_RUN = 9,
};
enum BlurUniform : GLint {
    BLUR_DIRECTION = 0,
    BLUR_TAPS = 1,
    BLUR_SIGMA_PX = 2,
    BLUR_DEPTH_TOLERANCE = 3,
    BLUR_PIXEL_SLOPE = 4,
};
// shaders/fibres/shading.frag has the blur's uniforms too (its vertical pass).
enum ShadingUniform : GLint {
    SHADING_COLOUR = 5,
    SHADING_OPACITY = 6,
    SHADING_VIEWPORT = 7,
    SHADING_PROJECTION = 8,
};

// The blur's depth sigma as a fraction of the sphere radius: across one tube
// the visible surface spans about one radius in depth, while two parts of a
// fibre that pass behind each other are at least two radii apart (they would
// otherwise be one surface), where exp(-0.5 (2 / 0.5)^2) ~ 3e-4 leaves them
// apart.
constexpr float DEPTH_TOLERANCE = 0.5f;
// Taps each side at most: the kernel costs 2 x taps texel fetches per pixel
// and pass, and wider blurs melt a tube into a flat band.
constexpr int MAX_BLUR_TAPS = 32;
// Hits nearer than the near plane times this are clipped, so the impostor
// quads, placed at least that far, are never clipped by the near plane.
constexpr float NEAR_MARGIN = 1.0f + 1.0e-4f;

// Beyond a few pixels the outline visibly flattens between spheres.
constexpr float MAX_LOD_TOLERANCE_PX = 4.0f;

// A style radius beyond any cell (1 m) only overflows the ray casting.
constexpr float MAX_RADIUS_UM = 1.0e6f;

// `value` when finite and within [low, high], the nearest bound when not,
// `low` for NaN: styles come from requests.
float sanitised(float value, float low, float high) {
    if (std::isnan(value)) {
        return low;
    }
    return std::clamp(value, low, high);
}

// For a full-frame pass over the impostors' z-buffer (bound, not written):
// the full-frame triangle lies at the far plane (0 in reversed Z), so
// GL_LESS passes only where an impostor was drawn.
void testOnlyFibrePixels() {
    glEnable(GL_DEPTH_TEST);
    glDepthMask(GL_FALSE);
    glDepthFunc(GL_LESS);
    glDisable(GL_BLEND);
    glDisable(GL_CULL_FACE);
}

void endFibrePixelTest() {
    glDepthMask(GL_TRUE);
    glDisable(GL_DEPTH_TEST);
}

} // namespace

LayerOutput MetaballRenderer::addPasses(FrameGraph& graph, const LayerFrame& frame,
                                        const std::string& layer, const std::string& key,
                                        const FibreSet& fibres, const FibreStyle& style) {
    MARION_ASSERT(frame.view.reversedZ,
                  "MetaballRenderer::addPasses(): the frame view must use reversed Z");
    ResourceManager& resources = frame.resources;
    const GpuFibres* gpu = &resources.dataset<GpuFibres>(
        "fibres/" + key, [&fibres] { return std::make_unique<GpuFibres>(fibres); });

    const Extent size = frame.size;
    const FrameView view = frame.view;
    const float styleRadius = sanitised(style.sphereRadiusUm, 0.0f, MAX_RADIUS_UM);
    const float opacity = sanitised(style.opacity, 0.0f, 1.0f);
    const float lodTolerance = sanitised(style.lodTolerancePx, 0.0f, MAX_LOD_TOLERANCE_PX);
    const auto blurRadius = sanitised(style.blurRadiusPx, 0.0f, static_cast<float>(MAX_BLUR_TAPS));
    const glm::vec3 colour{sanitised(style.colour.r, 0.0f, 1.0f),
                           sanitised(style.colour.g, 0.0f, 1.0f),
                           sanitised(style.colour.b, 0.0f, 1.0f)};

    // Lateral µm per pixel per µm of depth along each axis (the level of
    // detail takes the vertical one: pixels are square).
    const float slopeX = 2.0f / (view.projection[0][0] * static_cast<float>(size.width));
    const float slopeY = 2.0f / (view.projection[1][1] * static_cast<float>(size.height));

    struct Targets {
        FrameResource surface; // RGBA32UI G-buffer texel, shaders/fibres/gbuffer.glsl
        FrameResource depth;   // R32F linear depth, µm: the layer's depth
        FrameResource radius;  // R32F sphere radius, µm
        FrameResource zBuffer; // the impostors' depth: not far where a fibre is
    };
    Targets targets;
    graph.addPass({layer + ".impostors", layer, ""}, [&](FrameGraph::Builder& builder) {
        targets.surface = builder.create(layer + ".surface", {size, TextureFormat::RGBA32UI});
        targets.depth = builder.create(layer + ".depth", {size, TextureFormat::R32F});
        targets.radius = builder.create(layer + ".radius", {size, TextureFormat::R32F});
        targets.zBuffer = builder.create(layer + ".z-buffer", {size, TextureFormat::Depth32F});
        return [&resources, gpu, view, size, styleRadius, lodTolerance, pixelSlope = slopeY,
                t = targets](const FrameGraph::Resources& r) {
            const gl::Program& program = resources.program("fibres/impostors", IMPOSTORS);
            r.bindTargets({t.surface, t.depth, t.radius}, t.zBuffer);
            glDisable(GL_BLEND);
            glDisable(GL_CULL_FACE);
            glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
            glDepthMask(GL_TRUE);
            const GLuint noFibre[4] = {0u, 0u, 0u, 0u};
            const GLfloat empty[4] = {EMPTY_DEPTH, 0.0f, 0.0f, 0.0f};
            const GLfloat zeroes[4] = {0.0f, 0.0f, 0.0f, 0.0f};
            const GLfloat farthest = 0.0f; // reversed Z
            glClearBufferuiv(GL_COLOR, 0, noFibre);
            glClearBufferfv(GL_COLOR, 1, empty);
            glClearBufferfv(GL_COLOR, 2, zeroes);
            glClearBufferfv(GL_DEPTH, 0, &farthest);
            // Nearest surface wins: the union of the spheres.
            glEnable(GL_DEPTH_TEST);
            glDepthFunc(GL_GREATER);

            const GLuint id = program.id();
            glProgramUniformMatrix4fv(id, IMPOSTOR_VIEW, 1, GL_FALSE, glm::value_ptr(view.view));
            glProgramUniformMatrix4fv(id, IMPOSTOR_PROJECTION, 1, GL_FALSE,
                                      glm::value_ptr(view.projection));
            glProgramUniform2f(id, IMPOSTOR_VIEWPORT, static_cast<float>(size.width),
                               static_cast<float>(size.height));
            glProgramUniform1f(id, IMPOSTOR_NEAR, view.depth.nearPlane * NEAR_MARGIN);
            glProgramUniform1f(id, IMPOSTOR_FAR, view.depth.farPlane);
            glProgramUniform1f(id, IMPOSTOR_STYLE_RADIUS, styleRadius);
            glProgramUniform1i(id, IMPOSTOR_HAS_RADII, gpu->hasRadii() ? 1 : 0);
            glProgramUniform1f(id, IMPOSTOR_LOD_TOLERANCE, lodTolerance);
            glProgramUniform1f(id, IMPOSTOR_PIXEL_SLOPE, pixelSlope);
            glUseProgram(id);
            gpu->drawImpostors(IMPOSTOR_FIRST_RUN);
            glUseProgram(0);
        };
    });

    // The paper's approximation of a 2D trilateral filter: a horizontal then
    // a vertical 1D pass, each weighting by distance, depth, fibre id and
    // arc length. The vertical pass is the shading pass's first step, so the
    // blurred normals are shaded where they are made.
    struct Blur {
        int taps = 0; // 0: none
        float sigma = 0.25f;
    };
    Blur blur;
    if (blurRadius > 0.0f) {
        blur.taps = std::max(1, static_cast<int>(std::ceil(blurRadius)));
        blur.sigma = std::max(0.5f * blurRadius, 0.25f);
    }
    const auto setBlur = [](GLuint id, bool horizontal, const Blur& b, float pixelSlope) {
        glProgramUniform2i(id, BLUR_DIRECTION, horizontal ? 1 : 0, horizontal ? 0 : 1);
        glProgramUniform1i(id, BLUR_TAPS, b.taps);
        glProgramUniform1f(id, BLUR_SIGMA_PX, b.sigma);
        glProgramUniform1f(id, BLUR_DEPTH_TOLERANCE, DEPTH_TOLERANCE);
        glProgramUniform1f(id, BLUR_PIXEL_SLOPE, pixelSlope);
    };

    FrameResource surface = targets.surface;
    if (blur.taps > 0) {
        const std::string name = layer + ".blur.horizontal";
        FrameResource blurred;
        graph.addPass({name, layer, ""}, [&](FrameGraph::Builder& builder) {
            builder.read(surface);
            builder.read(targets.radius);
            builder.write(targets.zBuffer); // depth-tested against, not written
            blurred = builder.create(name, {size, TextureFormat::RGBA32UI});
            return [&resources, in = surface, radius = targets.radius, z = targets.zBuffer,
                    out = blurred, blur, slopeX, setBlur](const FrameGraph::Resources& r) {
                const gl::Program& program = resources.program("fibres/blur", BLUR);
                // Only where a fibre is, over an output cleared to "no fibre".
                r.bindTargets({out}, z);
                const GLuint noFibre[4] = {0u, 0u, 0u, 0u};
                glClearBufferuiv(GL_COLOR, 0, noFibre);
                testOnlyFibrePixels();
                const GLuint id = program.id();
                setBlur(id, true, blur, slopeX);
                glBindTextureUnit(0, r.texture(in));
                glBindTextureUnit(1, r.texture(radius));
                glUseProgram(id);
                drawFullscreenTriangle(resources);
                glUseProgram(0);
                endFibrePixelTest();
            };
        });
        surface = blurred;
    }

    FrameResource shaded;
    const std::string shadingName = layer + (blur.taps > 0 ? ".blur.vertical+shading" : ".shading");
    graph.addPass({shadingName, layer, ""}, [&](FrameGraph::Builder& builder) {
        builder.read(surface);
        builder.read(targets.radius);
        builder.write(targets.zBuffer);
        shaded = builder.create(layer + ".colour", {size, TextureFormat::RGBA16F});
        return
            [&resources, in = surface, radius = targets.radius, z = targets.zBuffer, out = shaded,
             view, size, colour, opacity, blur, slopeY, setBlur](const FrameGraph::Resources& r) {
                const gl::Program& program = resources.program("fibres/shading", SHADING);
                // Two draws against the impostors' z-buffer, each pixel written
                // once: the shading where a fibre is, then "no fibre" where none
                // is (see the FILL case of fibres/shading.frag).
                r.bindTargets({out}, z);
                testOnlyFibrePixels();
                const GLuint id = program.id();
                setBlur(id, false, blur, slopeY);
                const glm::mat4& p = view.projection;
                glProgramUniform3fv(id, SHADING_COLOUR, 1, glm::value_ptr(colour));
                glProgramUniform1f(id, SHADING_OPACITY, opacity);
                glProgramUniform2f(id, SHADING_VIEWPORT, static_cast<float>(size.width),
                                   static_cast<float>(size.height));
                glProgramUniform4f(id, SHADING_PROJECTION, p[0][0], p[1][1], p[2][0], p[2][1]);
                glBindTextureUnit(0, r.texture(in));
                glBindTextureUnit(1, r.texture(radius));
                glUseProgram(id);
                drawFullscreenTriangle(resources);
                glDepthFunc(GL_EQUAL); // the rest
                glUseProgram(resources.program("fibres/shading-fill", SHADING_FILL).id());
                drawFullscreenTriangle(resources);
                glUseProgram(0);
                endFibrePixelTest();
            };
    });
    // Every sphere lies in the centres' boxes grown by the largest radius;
    // the blur reads up to its taps beyond a fibre pixel.
    const float reachUm = gpu->hasRadii() ? gpu->maxRadius() : styleRadius;
    const PixelRect spheres = screenFootprint(view, size, gpu->centreBounds(), reachUm);
    return {shaded, targets.depth, grow(spheres, blur.taps + 1, size)};
}

} // namespace marion
