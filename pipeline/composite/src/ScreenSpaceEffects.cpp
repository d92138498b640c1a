#include <marion/composite/ScreenSpaceEffects.h>
#include <marion/core/Assert.h>
#include <marion/core/Fullscreen.h>
#include <marion/core/OpenGL.h>

#include <glm/gtc/type_ptr.hpp>
#include <glm/vec4.hpp>

#include <algorithm>
#include <cmath>

namespace marion {
namespace {

const ProgramDesc AMBIENT_OCCLUSION{
    "common/fullscreen.vert", "effects/ambient_occlusion.frag", "", {}};
const ProgramDesc AMBIENT_OCCLUSION_BLUR{
    "common/fullscreen.vert", "effects/ambient_occlusion_blur.frag", "", {}};
const ProgramDesc DEPTH_OF_FIELD{"common/fullscreen.vert", "effects/depth_of_field.frag", "", {}};
const ProgramDesc FOG{"common/fullscreen.vert", "effects/fog.frag", "", {}};

// Uniform locations fixed by layout(location) in shaders/effects/*.frag.
enum AmbientOcclusionUniform : GLint { AO_PROJECTION = 0, AO_RADIUS = 1, AO_SAMPLES = 2 };
enum AmbientOcclusionBlurUniform : GLint { BLUR_STRENGTH = 0, BLUR_RADIUS = 1 };
enum DepthOfFieldUniform : GLint { DOF_FOCUS = 0, DOF_MAX_COC = 1, DOF_SAMPLES = 2 };
enum FogUniform : GLint { FOG_NEAR = 0, FOG_INVERSE_RANGE = 1, FOG_TAU = 2, FOG_COLOUR = 3 };

constexpr int MAX_SAMPLES = 64;
// The circle of confusion at infinity for strength 1, as a fraction of the
// frame height: the field of view is vertical, so the blur keeps its angular
// size whatever the aspect ratio (15 px at 720p).
constexpr float MAX_COC_FRACTION = 1.0f / 48.0f;
// Optical depth at the far plane for density 1: 95 % fog there.
constexpr float FOG_OPTICAL_DEPTH = 3.0f;

void checkFrame(const EffectFrame& frame, FrameResource colour, FrameResource depth,
                const char* function) {
    MARION_ASSERT(colour.valid() && depth.valid(), function);
    MARION_ASSERT(!frame.size.empty(), function);
    // viewPosition() in view_depth.glsl divides by these.
    MARION_ASSERT(frame.view.projection[0][0] != 0.0f && frame.view.projection[1][1] != 0.0f,
                  function);
}

// State every effect pass sets itself: a full-screen triangle, nothing else.
void drawEffect(ResourceManager& resources, GLuint program) {
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_BLEND);
    glDisable(GL_CULL_FACE);
    glUseProgram(program);
    drawFullscreenTriangle(resources);
    glUseProgram(0);
}

// The view-axis depth of world point `point`.
float viewDepth(const FrameView& view, glm::vec3 point) {
    return -(view.view * glm::vec4(point, 1.0f)).z;
}

} // namespace

FrameResource addAmbientOcclusion(FrameGraph& graph, const EffectFrame& frame, FrameResource colour,
                                  FrameResource depth, float strength, int samples,
                                  float radiusUm) {
    checkFrame(frame, colour, depth, "addAmbientOcclusion(): invalid frame or inputs");
    MARION_ASSERT(strength > 0.0f && strength <= 1.0f,
                  "addAmbientOcclusion(): strength must be in (0, 1]");
    MARION_ASSERT(samples >= 1 && samples <= MAX_SAMPLES,
                  "addAmbientOcclusion(): samples must be in 1..64");
    MARION_ASSERT(std::isfinite(radiusUm) && radiusUm >= 0.0f,
                  "addAmbientOcclusion(): radius must be finite and not negative");
    ResourceManager& resources = frame.resources;
    const Extent size = frame.size;
    const glm::mat4 projection = frame.view.projection;

    FrameResource obscurance;
    const PassInfo obscurancePass{"effects.ambient_occlusion", "", "ambient_occlusion"};
    graph.addPass(obscurancePass, [&](FrameGraph::Builder& builder) {
        builder.read(depth);
        obscurance =
            builder.create("effects.ambient_occlusion.obscurance", {size, TextureFormat::R32F});
        return [&resources, depth, obscurance, projection, samples,
                radiusUm](const FrameGraph::Resources& r) {
            const GLuint program =
                resources.program("effects/ambient_occlusion", AMBIENT_OCCLUSION).id();
            r.bindTargets({obscurance});
            glProgramUniformMatrix4fv(program, AO_PROJECTION, 1, GL_FALSE,
                                      glm::value_ptr(projection));
            glProgramUniform1f(program, AO_RADIUS, radiusUm);
            glProgramUniform1i(program, AO_SAMPLES, samples);
            glBindTextureUnit(0, r.texture(depth));
            drawEffect(resources, program);
        };
    });

    FrameResource output;
    const PassInfo blurPass{"effects.ambient_occlusion.blur", "", "ambient_occlusion"};
    graph.addPass(blurPass, [&](FrameGraph::Builder& builder) {
        builder.read(colour);
        builder.read(depth);
        builder.read(obscurance);
        output = builder.create("effects.ambient_occlusion.colour", {size, TextureFormat::RGBA16F});
        return [&resources, colour, depth, obscurance, output, strength,
                radiusUm](const FrameGraph::Resources& r) {
            const GLuint program =
                resources.program("effects/ambient_occlusion_blur", AMBIENT_OCCLUSION_BLUR).id();
            r.bindTargets({output});
            glProgramUniform1f(program, BLUR_STRENGTH, strength);
            glProgramUniform1f(program, BLUR_RADIUS, radiusUm);
            glBindTextureUnit(0, r.texture(colour));
            glBindTextureUnit(1, r.texture(depth));
            glBindTextureUnit(2, r.texture(obscurance));
            drawEffect(resources, program);
        };
    });
    return output;
}

FrameResource addDepthOfField(FrameGraph& graph, const EffectFrame& frame, FrameResource colour,
                              FrameResource depth, float strength, int samples, float focusUm) {
    checkFrame(frame, colour, depth, "addDepthOfField(): invalid frame or inputs");
    MARION_ASSERT(strength > 0.0f && strength <= 1.0f,
                  "addDepthOfField(): strength must be in (0, 1]");
    MARION_ASSERT(samples >= 1 && samples <= MAX_SAMPLES,
                  "addDepthOfField(): samples must be in 1..64");
    MARION_ASSERT(std::isfinite(focusUm), "addDepthOfField(): focus must be finite");
    ResourceManager& resources = frame.resources;
    const Extent size = frame.size;
    // A focus point behind the eye (or on it) focuses at the near plane.
    const float focus = std::max(focusUm > 0.0f ? focusUm : viewDepth(frame.view, frame.focusUm),
                                 std::max(frame.view.depth.nearPlane, 1.0e-30f));
    const float maxCoc = strength * MAX_COC_FRACTION * static_cast<float>(size.height);

    FrameResource output;
    const PassInfo pass{"effects.depth_of_field", "", "depth_of_field"};
    graph.addPass(pass, [&](FrameGraph::Builder& builder) {
        builder.read(colour);
        builder.read(depth);
        output = builder.create("effects.depth_of_field.colour", {size, TextureFormat::RGBA16F});
        return [&resources, colour, depth, output, focus, maxCoc,
                samples](const FrameGraph::Resources& r) {
            const GLuint program = resources.program("effects/depth_of_field", DEPTH_OF_FIELD).id();
            r.bindTargets({output});
            glProgramUniform1f(program, DOF_FOCUS, focus);
            glProgramUniform1f(program, DOF_MAX_COC, maxCoc);
            glProgramUniform1i(program, DOF_SAMPLES, samples);
            glBindTextureUnit(0, r.texture(colour));
            glBindTextureUnit(1, r.texture(depth));
            drawEffect(resources, program);
        };
    });
    return output;
}

FrameResource addFog(FrameGraph& graph, const EffectFrame& frame, FrameResource colour,
                     FrameResource depth, float density, glm::vec3 fogColourLinear) {
    checkFrame(frame, colour, depth, "addFog(): invalid frame or inputs");
    MARION_ASSERT(density > 0.0f && density <= 1.0f, "addFog(): density must be in (0, 1]");
    MARION_ASSERT(std::isfinite(fogColourLinear.r) && std::isfinite(fogColourLinear.g) &&
                      std::isfinite(fogColourLinear.b),
                  "addFog(): fog colour must be finite");
    ResourceManager& resources = frame.resources;
    const Extent size = frame.size;
    const float nearPlane = frame.view.depth.nearPlane;
    const double range =
        static_cast<double>(frame.view.depth.farPlane) - static_cast<double>(nearPlane);
    // A collapsed range puts everything past the near plane in full fog.
    const auto inverseRange = static_cast<float>(range > 1.0e-30 ? 1.0 / range : 1.0e30);
    const float opticalDepth = density * FOG_OPTICAL_DEPTH;

    FrameResource output;
    const PassInfo pass{"effects.fog", "", "fog"};
    graph.addPass(pass, [&](FrameGraph::Builder& builder) {
        builder.read(colour);
        builder.read(depth);
        output = builder.create("effects.fog.colour", {size, TextureFormat::RGBA16F});
        return [&resources, colour, depth, output, nearPlane, inverseRange, opticalDepth,
                fogColourLinear](const FrameGraph::Resources& r) {
            const GLuint program = resources.program("effects/fog", FOG).id();
            r.bindTargets({output});
            glProgramUniform1f(program, FOG_NEAR, nearPlane);
            glProgramUniform1f(program, FOG_INVERSE_RANGE, inverseRange);
            glProgramUniform1f(program, FOG_TAU, opticalDepth);
            glProgramUniform3fv(program, FOG_COLOUR, 1, glm::value_ptr(fogColourLinear));
            glBindTextureUnit(0, r.texture(colour));
            glBindTextureUnit(1, r.texture(depth));
            drawEffect(resources, program);
        };
    });
    return output;
}

} // namespace marion
