#include <marion/composite/ScreenSpaceEffects.h>
#include <marion/core/Assert.h>
#include <marion/gl/Fullscreen.h>
#include <marion/gl/OpenGL.h>

#include <glm/gtc/type_ptr.hpp>
#include <glm/vec4.hpp>

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>

namespace marion {
namespace {

const ProgramDesc AMBIENT_OCCLUSION{
    "common/fullscreen.vert", "effects/ambient_occlusion.frag", "", {}};

// Uniform locations fixed by layout(location) in shaders/effects/*.frag.
enum AmbientOcclusionUniform : GLint { AO_PROJECTION = 0, AO_RADIUS = 1, AO_SAMPLES = 2 };
enum AmbientOcclusionBlurUniform : GLint { BLUR_STRENGTH = 0, BLUR_RADIUS = 1 };
enum DepthOfFieldUniform : GLint { DOF_FOCUS = 0, DOF_MAX_COC = 1, DOF_SAMPLES = 2 };
// shaders/effects/fog.glsl, in fog.frag and the fused AO blur alike.
enum FogUniform : GLint { FOG_NEAR = 10, FOG_INVERSE_RANGE = 11, FOG_TAU = 12, FOG_COLOUR = 13 };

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

// The program of effect `name` (shaders/effects/<name>.frag) with the fused
// steps it takes, each a define and a suffix of its cache name.
const gl::Program& effectProgram(ResourceManager& resources, const std::string& name, bool fog,
                                 bool present) {
    ProgramDesc desc{"common/fullscreen.vert", "effects/" + name + ".frag", "", {}};
    std::string key = "effects/" + name;
    if (fog) {
        desc.defines.push_back({"FOG", "1"});
        key += "/fog";
    }
    if (present) {
        desc.defines.push_back({"PRESENT", "1"});
        key += "/present";
    }
    return resources.program(key, desc);
}

std::string passName(std::string name, bool fog, bool present) {
    return name + (fog ? "+fog" : "") + (present ? "+present" : "");
}

// What an effect pass writes: a new colour of `size`, or the frame's output.
FrameResource createOutput(FrameGraph::Builder& builder, const std::string& name, Extent size,
                           const std::optional<PresentTarget>& present) {
    if (present) {
        builder.write(present->output);
        return {};
    }
    return builder.create(name, {size, TextureFormat::RGBA16F});
}

void bindOutput(const FrameGraph::Resources& r, FrameResource output,
                const std::optional<PresentTarget>& present, GLuint program) {
    if (present) {
        bindPresentTarget(r, *present, program);
    } else {
        r.bindTargets({output});
    }
}

void checkFog(const FogSettings& fog) {
    MARION_ASSERT(fog.density > 0.0f && fog.density <= 1.0f, "addFog(): density must be in (0, 1]");
    MARION_ASSERT(std::isfinite(fog.colourLinear.r) && std::isfinite(fog.colourLinear.g) &&
                      std::isfinite(fog.colourLinear.b),
                  "addFog(): fog colour must be finite");
}

// shaders/effects/fog.glsl's uniforms for `fog` over the frame's depth range.
struct FogUniforms {
    float nearPlane;
    float inverseRange;
    float opticalDepth;
    glm::vec3 colourLinear;

    FogUniforms(const FrameView& view, const FogSettings& fog)
        : nearPlane(view.depth.nearPlane)
        , opticalDepth(fog.density * FOG_OPTICAL_DEPTH)
        , colourLinear(fog.colourLinear) {
        const double range =
            static_cast<double>(view.depth.farPlane) - static_cast<double>(nearPlane);
        // A collapsed range puts everything past the near plane in full fog.
        inverseRange = static_cast<float>(range > 1.0e-30 ? 1.0 / range : 1.0e30);
    }
    void set(GLuint program) const {
        glProgramUniform1f(program, FOG_NEAR, nearPlane);
        glProgramUniform1f(program, FOG_INVERSE_RANGE, inverseRange);
        glProgramUniform1f(program, FOG_TAU, opticalDepth);
        glProgramUniform3fv(program, FOG_COLOUR, 1, glm::value_ptr(colourLinear));
    }
};

// The view-axis depth of world point `point`.
float viewDepth(const FrameView& view, glm::vec3 point) {
    return -(view.view * glm::vec4(point, 1.0f)).z;
}

} // namespace

FrameResource addAmbientOcclusion(FrameGraph& graph, const EffectFrame& frame, FrameResource colour,
                                  FrameResource depth, float strength, int samples, float radiusUm,
                                  const std::optional<FogSettings>& fog,
                                  const std::optional<PresentTarget>& present) {
    checkFrame(frame, colour, depth, "addAmbientOcclusion(): invalid frame or inputs");
    MARION_ASSERT(strength > 0.0f && strength <= 1.0f,
                  "addAmbientOcclusion(): strength must be in (0, 1]");
    MARION_ASSERT(samples >= 1 && samples <= MAX_SAMPLES,
                  "addAmbientOcclusion(): samples must be in 1..64");
    MARION_ASSERT(std::isfinite(radiusUm) && radiusUm >= 0.0f,
                  "addAmbientOcclusion(): radius must be finite and not negative");
    if (fog) {
        checkFog(*fog);
    }
    ResourceManager& resources = frame.resources;
    const Extent size = frame.size;
    const glm::mat4 projection = frame.view.projection;

    FrameResource obscurance;
    const PassInfo obscurancePass{"effects.ambient_occlusion", "", "ambient_occlusion"};
    graph.addPass(obscurancePass, [&](FrameGraph::Builder& builder) {
        builder.read(depth);
        obscurance =
            builder.create("effects.ambient_occlusion.obscurance", {size, TextureFormat::RG32F});
        return [&resources, depth, obscurance, projection, samples, radiusUm,
                size](const FrameGraph::Resources& r) {
            const GLuint program =
                resources.program("effects/ambient_occlusion", AMBIENT_OCCLUSION).id();
            r.bindTargets({obscurance});
            glProgramUniformMatrix4fv(program, AO_PROJECTION, 1, GL_FALSE,
                                      glm::value_ptr(projection));
            glProgramUniform1f(program, AO_RADIUS, radiusUm);
            glProgramUniform1i(program, AO_SAMPLES, samples);
            glBindTextureUnit(0, r.texture(depth));
            setRenderAreaUniform(program, r.renderArea(size));
            drawEffect(resources, program);
        };
    });

    FrameResource output;
    const std::optional<FogUniforms> fogUniforms =
        fog ? std::optional<FogUniforms>(FogUniforms(frame.view, *fog)) : std::nullopt;
    const PassInfo blurPass{
        passName("effects.ambient_occlusion.blur", fog.has_value(), present.has_value()), "",
        fog ? "ambient_occlusion+fog" : "ambient_occlusion"};
    graph.addPass(blurPass, [&](FrameGraph::Builder& builder) {
        builder.read(colour);
        builder.read(obscurance); // with the depth beside it
        output = createOutput(builder, "effects.ambient_occlusion.colour", size, present);
        return [&resources, colour, obscurance, output, strength, radiusUm, fogUniforms, present,
                size](const FrameGraph::Resources& r) {
            const GLuint program = effectProgram(resources, "ambient_occlusion_blur",
                                                 fogUniforms.has_value(), present.has_value())
                                       .id();
            bindOutput(r, output, present, program);
            glProgramUniform1f(program, BLUR_STRENGTH, strength);
            glProgramUniform1f(program, BLUR_RADIUS, radiusUm);
            if (fogUniforms) {
                fogUniforms->set(program);
            }
            glBindTextureUnit(0, r.texture(colour));
            glBindTextureUnit(2, r.texture(obscurance));
            setRenderAreaUniform(program, r.renderArea(size));
            drawEffect(resources, program);
        };
    });
    return output;
}

FrameResource addDepthOfField(FrameGraph& graph, const EffectFrame& frame, FrameResource colour,
                              FrameResource depth, float strength, int samples, float focusUm,
                              const std::optional<PresentTarget>& present) {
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
    // The blur spreads a near object's colour up to the largest circle of
    // confusion beyond where it is.
    if (const std::optional<PixelRect> area = graph.renderArea()) {
        graph.setRenderArea(grow(*area, static_cast<int>(std::ceil(maxCoc)) + 1, size));
    }

    FrameResource output;
    const PassInfo pass{passName("effects.depth_of_field", false, present.has_value()), "",
                        "depth_of_field"};
    graph.addPass(pass, [&](FrameGraph::Builder& builder) {
        builder.read(colour);
        builder.read(depth);
        output = createOutput(builder, "effects.depth_of_field.colour", size, present);
        return [&resources, colour, depth, output, focus, maxCoc, samples, present,
                size](const FrameGraph::Resources& r) {
            const GLuint program =
                effectProgram(resources, "depth_of_field", false, present.has_value()).id();
            bindOutput(r, output, present, program);
            glProgramUniform1f(program, DOF_FOCUS, focus);
            glProgramUniform1f(program, DOF_MAX_COC, maxCoc);
            glProgramUniform1i(program, DOF_SAMPLES, samples);
            glBindTextureUnit(0, r.texture(colour));
            glBindTextureUnit(1, r.texture(depth));
            setRenderAreaUniform(program, r.renderArea(size));
            drawEffect(resources, program);
        };
    });
    return output;
}

FrameResource addFog(FrameGraph& graph, const EffectFrame& frame, FrameResource colour,
                     FrameResource depth, const FogSettings& fog,
                     const std::optional<PresentTarget>& present) {
    checkFrame(frame, colour, depth, "addFog(): invalid frame or inputs");
    checkFog(fog);
    ResourceManager& resources = frame.resources;
    const Extent size = frame.size;
    const FogUniforms uniforms(frame.view, fog);

    FrameResource output;
    const PassInfo pass{passName("effects.fog", false, present.has_value()), "", "fog"};
    graph.addPass(pass, [&](FrameGraph::Builder& builder) {
        builder.read(colour);
        builder.read(depth);
        output = createOutput(builder, "effects.fog.colour", size, present);
        return [&resources, colour, depth, output, uniforms,
                present](const FrameGraph::Resources& r) {
            const GLuint program = effectProgram(resources, "fog", false, present.has_value()).id();
            bindOutput(r, output, present, program);
            uniforms.set(program);
            glBindTextureUnit(0, r.texture(colour));
            glBindTextureUnit(1, r.texture(depth));
            drawEffect(resources, program);
        };
    });
    return output;
}

} // namespace marion
