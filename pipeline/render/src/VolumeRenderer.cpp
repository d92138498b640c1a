#include <marion/gl/Fullscreen.h>
#include <marion/gl/OpenGL.h>
#include <marion/processing/Resample.h>
#include <marion/render/GpuVolume.h>
#include <marion/render/ScreenFootprint.h>
#include <marion/render/VolumeRenderer.h>

#include <glm/common.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <glm/mat3x3.hpp>
#include <glm/mat4x4.hpp>
#include <glm/matrix.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>

namespace marion {
namespace {

// The GPU copy of `volume` as this device can hold it: one 3D texture has at
// most GL_MAX_3D_TEXTURE_SIZE voxels a side, so a larger stack is re-sampled
// (trilinear, for display only; the CPU data stays whole) to the largest grid
// that fits, with a warning, instead of failing every frame.
std::unique_ptr<GpuVolume> uploadFitting(const Volume& volume) {
    GLint limit = 0;
    glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &limit);
    const glm::ivec3 dims = volume.dims();
    if (limit < 2 || (dims.x <= limit && dims.y <= limit && dims.z <= limit)) {
        return std::make_unique<GpuVolume>(volume);
    }
    glm::vec3 voxel = volume.voxelSizeUm();
    for (int axis = 0; axis < 3; ++axis) {
        if (dims[axis] > limit) {
            // resampleVolume places floor(extent / size) + 1 centres: limit.
            voxel[axis] *=
                static_cast<float>(dims[axis] - 1) / static_cast<float>(limit - 1) * (1.0f + 1e-5f);
        }
    }
    const Volume fitted = resampleVolume(volume, voxel);
    spdlog::warn("volume \"{}\" of {}x{}x{} voxels exceeds this device's 3D texture limit of {} "
                 "per side; showing it re-sampled to {}x{}x{}",
                 volume.name(), dims.x, dims.y, dims.z, limit, fitted.dims().x, fitted.dims().y,
                 fitted.dims().z);
    return std::make_unique<GpuVolume>(fitted);
}

// Uniform locations fixed by layout(location) in shaders/volume/raycast.frag
// (a mat4 takes four locations, a mat3 three).
enum Uniform : GLint {
    INVERSE_PROJECTION = 0,
    EYE_TO_WORLD = 4,
    EYE_IN_BOX = 7,
    BOX_HALF_SIZE = 8,
    VIEWPORT = 9,
    DEPTH_RANGE = 10,
    STEP = 11,
    WINDOW = 12,
    COLOUR = 13,
    OPACITY = 14,
    SURFACE_THRESHOLD = 15,
    DEPTH_CUE = 16,
};

// The transfer function's opacity is that of this length of material at
// full windowed intensity, so the image does not change with the step.
constexpr float OPACITY_REFERENCE_UM = 1.0f;
// Narrowest window: about one level of a 16-bit volume.
constexpr float MIN_WINDOW = 1.0e-5f;
// The depth threshold stays below early termination (0.99 in the shader),
// or a ray could stop before it crosses; above 0 so empty rays never do.
constexpr float MIN_SURFACE_THRESHOLD = 1.0e-3f;
constexpr float MAX_SURFACE_THRESHOLD = 0.99f;

const ProgramDesc RAYCAST{"common/fullscreen.vert",
                          "volume/raycast.frag",
                          "",
                          {{"MAX_STEPS", std::to_string(VolumeRenderer::MAX_STEPS)}}};

float finiteOr(float value, float fallback) noexcept {
    return std::isfinite(value) ? value : fallback;
}

// Everything the pass needs, fixed when it is added.
struct Raycast {
    glm::mat4 inverseProjection{1.0f};
    glm::mat3 eyeToWorld{1.0f};
    glm::vec3 eyeInBox{0.0f};
    glm::vec3 boxHalfSize{0.5f};
    glm::vec2 viewport{1.0f};
    glm::vec2 depthRange{0.0f, 1.0f};
    glm::vec2 step{0.1f, 1.0f};
    glm::vec2 window{0.0f, 1.0f};
    glm::vec3 colour{1.0f};
    float opacity = 1.0f;
    float surfaceThreshold = 0.5f;
    glm::vec2 depthCue{0.0f, 1.0f};
};

Raycast makeRaycast(const LayerFrame& frame, const GpuVolume& volume, const VolumeStyle& style) {
    const VolumeStyle defaults;
    Raycast ray;
    // Inverses in double: with a near plane of 1e-4 µm and a far one of 1e6
    // the projection's entries span ten orders of magnitude.
    const glm::dmat4 view(frame.view.view);
    const glm::dmat4 eyeToWorld = glm::inverse(view);
    ray.inverseProjection = glm::mat4(glm::inverse(glm::dmat4(frame.view.projection)));
    ray.eyeToWorld = glm::mat3(glm::dmat3(eyeToWorld));
    const glm::dvec3 boxMin(volume.boxMinUm());
    const glm::dvec3 boxMax(volume.boxMaxUm());
    const glm::dvec3 centre = 0.5 * (boxMin + boxMax);
    // Relative to the box centre, so positions along the ray keep float
    // precision wherever the cell sits in the world.
    ray.eyeInBox = glm::vec3(glm::dvec3(eyeToWorld[3]) - centre);
    ray.boxHalfSize = glm::vec3(0.5 * (boxMax - boxMin));
    ray.viewport =
        glm::vec2(static_cast<float>(frame.size.width), static_cast<float>(frame.size.height));
    ray.depthRange = {frame.view.depth.nearPlane, frame.view.depth.farPlane};

    const glm::vec3 voxel = volume.voxelSizeUm();
    const float minStep = VolumeRenderer::MIN_STEP_VOXELS * std::min({voxel.x, voxel.y, voxel.z});
    const float stepUm = finiteOr(style.stepUm, defaults.stepUm);
    ray.step = {std::max(stepUm > 0.0f ? stepUm : defaults.stepUm, minStep),
                1.0f / OPACITY_REFERENCE_UM};

    const float window = std::max(finiteOr(style.window, defaults.window), MIN_WINDOW);
    const float level = finiteOr(style.level, defaults.level);
    ray.window = {level - 0.5f * window, 1.0f / window};
    ray.colour = glm::max(glm::vec3(finiteOr(style.colour.r, 0.0f), finiteOr(style.colour.g, 0.0f),
                                    finiteOr(style.colour.b, 0.0f)),
                          glm::vec3(0.0f));
    ray.opacity = std::clamp(finiteOr(style.opacity, defaults.opacity), 0.0f, 1.0f);
    ray.surfaceThreshold = std::clamp(finiteOr(style.surfaceThreshold, defaults.surfaceThreshold),
                                      MIN_SURFACE_THRESHOLD, MAX_SURFACE_THRESHOLD);

    // The depth cue spans the box's depth as seen from the eye.
    double nearest = std::numeric_limits<double>::infinity();
    double farthest = -nearest;
    for (int corner = 0; corner < 8; ++corner) {
        const glm::dvec3 p((corner & 1) != 0 ? boxMax.x : boxMin.x,
                           (corner & 2) != 0 ? boxMax.y : boxMin.y,
                           (corner & 4) != 0 ? boxMax.z : boxMin.z);
        const double depth = -(view * glm::dvec4(p, 1.0)).z;
        nearest = std::min(nearest, depth);
        farthest = std::max(farthest, depth);
    }
    nearest = std::max(nearest, 0.0);
    ray.depthCue = {static_cast<float>(nearest),
                    static_cast<float>(1.0 / std::max(farthest - nearest, 1.0e-12))};
    return ray;
}

void setUniforms(GLuint program, const Raycast& ray) {
    glProgramUniformMatrix4fv(program, INVERSE_PROJECTION, 1, GL_FALSE,
                              glm::value_ptr(ray.inverseProjection));
    glProgramUniformMatrix3fv(program, EYE_TO_WORLD, 1, GL_FALSE, glm::value_ptr(ray.eyeToWorld));
    glProgramUniform3fv(program, EYE_IN_BOX, 1, glm::value_ptr(ray.eyeInBox));
    glProgramUniform3fv(program, BOX_HALF_SIZE, 1, glm::value_ptr(ray.boxHalfSize));
    glProgramUniform2fv(program, VIEWPORT, 1, glm::value_ptr(ray.viewport));
    glProgramUniform2fv(program, DEPTH_RANGE, 1, glm::value_ptr(ray.depthRange));
    glProgramUniform2fv(program, STEP, 1, glm::value_ptr(ray.step));
    glProgramUniform2fv(program, WINDOW, 1, glm::value_ptr(ray.window));
    glProgramUniform3fv(program, COLOUR, 1, glm::value_ptr(ray.colour));
    glProgramUniform1f(program, OPACITY, ray.opacity);
    glProgramUniform1f(program, SURFACE_THRESHOLD, ray.surfaceThreshold);
    glProgramUniform2fv(program, DEPTH_CUE, 1, glm::value_ptr(ray.depthCue));
}

} // namespace

LayerOutput VolumeRenderer::addPasses(FrameGraph& graph, const LayerFrame& frame,
                                      const std::string& layer, const std::string& key,
                                      const Volume& volume, const VolumeStyle& style) {
    const std::string datasetId = "volume/" + key;
    const GpuVolume& gpu =
        frame.resources.dataset<GpuVolume>(datasetId, [&volume] { return uploadFitting(volume); });
    const Raycast ray = makeRaycast(frame, gpu, style);

    LayerOutput output;
    ResourceManager& resources = frame.resources;
    const Extent size = frame.size;
    // The rays that meet the box; every other pixel of the area is written
    // empty.
    output.footprint = screenFootprint(frame.view, size, gpu.boxMinUm(), gpu.boxMaxUm());
    graph.addPass({layer + ".raycast", layer, ""}, [&](FrameGraph::Builder& builder) {
        output.colour = builder.create(layer + ".colour", {size, TextureFormat::RGBA16F});
        output.depth = builder.create(layer + ".depth", {size, TextureFormat::R32F});
        return [&resources, datasetId, ray, output](const FrameGraph::Resources& r) {
            // Found by ID, not held by reference: a dataset dropped between setup
            // and execution is then a ResourceNotFound, not a dangling reference.
            const auto& target = resources.dataset<GpuVolume>(datasetId);
            const gl::Program& program = resources.program("volume/raycast", RAYCAST);
            setUniforms(program.id(), ray);
            r.bindTargets({output.colour, output.depth});
            glDisable(GL_DEPTH_TEST);
            glDisable(GL_BLEND);
            glDisable(GL_CULL_FACE);
            glBindTextureUnit(0, target.texture().id());
            glBindSampler(0, 0);
            glUseProgram(program.id());
            drawFullscreenTriangle(resources);
            glUseProgram(0);
        };
    });
    return output;
}

} // namespace marion
