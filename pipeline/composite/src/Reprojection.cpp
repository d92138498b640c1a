#include <marion/composite/Reprojection.h>
#include <marion/core/Error.h>
#include <marion/gl/Fullscreen.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/ReversedZ.h>
#include <marion/render/LayerPasses.h>

#include <glm/geometric.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <glm/matrix.hpp>
#include <glm/trigonometric.hpp>
#include <glm/vec2.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace marion {
namespace {

const ProgramDesc ENCODE{"common/fullscreen.vert", "composite/depth_encode.frag", "", {}};
const ProgramDesc WARP{"composite/reproject.vert", "composite/reproject.frag", "", {}};
const ProgramDesc WARP_POINTS{
    "composite/reproject.vert", "composite/reproject.frag", "", {{"POINTS", "1"}}};
const ProgramDesc FILL{"common/fullscreen.vert", "composite/reproject_fill.frag", "", {}};
const ProgramDesc SPLAT_NEAREST{"", "", "composite/reproject_splat.comp", {{"SPLAT_PASS", "1"}}};
const ProgramDesc SPLAT_COLOUR{"", "", "composite/reproject_splat.comp", {{"SPLAT_PASS", "2"}}};
const ProgramDesc FILL_KEYS{
    "common/fullscreen.vert", "composite/reproject_fill.frag", "", {{"NEAREST_KEYS", "1"}}};

// layout(location) of the uniforms in shaders/composite/.
constexpr GLint ENCODE_DISTANCE = 0;
constexpr GLint WARP_COLOUR_SIZE = 0;
constexpr GLint WARP_DEPTH_SIZE = 1;
constexpr GLint WARP_GRID_STEP = 2;
constexpr GLint WARP_EYE_TO_WORLD = 3;
constexpr GLint WARP_SOURCE_TAN = 7;
constexpr GLint WARP_SOURCE_DISTANCE = 8;
constexpr GLint WARP_VIEW_PROJECTION = 9;
constexpr GLint WARP_TEAR = 13;
constexpr GLint WARP_GRID = 14;
constexpr GLint WARP_COLOUR_TOP_DOWN = 15;
constexpr GLint SPLAT_POINT_SCALE = 16;
constexpr GLint SPLAT_VIEW = 17;
constexpr GLint FILL_RADIUS = 0;

constexpr float CODE_STEPS = 65534.0f;

// A render target of one colour attachment (and a depth one), remade when
// the size changes.
RenderTarget& targetOf(std::unique_ptr<RenderTarget>& target, const RenderTargetDesc& desc,
                       Extent size, const char* label) {
    if (!target || target->size() != size) {
        target.reset();
        target = std::make_unique<RenderTarget>(desc, size, label);
    }
    return *target;
}

// A texture of `format` holding `size`, remade when the size changes.
void textureOf(gl::Texture& texture, Extent& current, GLenum format, Extent size, GLint filter) {
    if (texture && current == size) {
        return;
    }
    texture = gl::Texture(GL_TEXTURE_2D);
    glTextureStorage2D(texture.id(), 1, format, size.width, size.height);
    glTextureParameteri(texture.id(), GL_TEXTURE_MIN_FILTER, filter);
    glTextureParameteri(texture.id(), GL_TEXTURE_MAG_FILTER, filter);
    glTextureParameteri(texture.id(), GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTextureParameteri(texture.id(), GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    current = size;
}

// A reversed-Z projection with the far plane at infinity: depth near / z,
// 1 at the near plane, 0 at infinity, where background directions land.
glm::mat4 infiniteReversedZ(float fovYRadians, float aspect, float nearPlane) {
    const float f = 1.0f / std::tan(fovYRadians * 0.5f);
    glm::mat4 m(0.0f);
    m[0][0] = f / aspect;
    m[1][1] = f;
    m[2][3] = -1.0f;
    m[3][2] = nearPlane;
    return m;
}

// tan(fov / 2) times the aspect, and tan(fov / 2): an eye-space direction
// through NDC (x, y) is (x * t.x, y * t.y, -1).
glm::vec2 tangents(const Camera& camera, Extent size) {
    const float t = std::tan(glm::radians(camera.fovDeg) * 0.5f);
    return {t * static_cast<float>(size.width) / static_cast<float>(size.height), t};
}

} // namespace

std::uint16_t DepthCode::encode(float depth, float distance) noexcept {
    if (!(depth > 0.0f) || !(depth < 0.1f * EMPTY_DEPTH) || !(distance > 0.0f) ||
        !std::isfinite(distance)) {
        return EMPTY;
    }
    const float t = std::log(depth / (distance * MIN_RATIO)) / std::log(MAX_RATIO / MIN_RATIO);
    return static_cast<std::uint16_t>(1.0f +
                                      std::floor(std::clamp(t, 0.0f, 1.0f) * CODE_STEPS + 0.5f));
}

float DepthCode::decode(std::uint16_t code, float distance) noexcept {
    if (code == EMPTY) {
        return std::numeric_limits<float>::infinity();
    }
    const float t = static_cast<float>(code - 1) / CODE_STEPS;
    return distance * MIN_RATIO * std::exp(t * std::log(MAX_RATIO / MIN_RATIO));
}

float DepthCode::distanceOf(const Camera& camera) noexcept {
    return glm::length(camera.eye - camera.target);
}

CameraOffset cameraOffset(const Camera& from, const Camera& to) noexcept {
    const auto angle = [](glm::vec3 a, glm::vec3 b) {
        const float la = glm::length(a);
        const float lb = glm::length(b);
        if (!(la > 0.0f) || !(lb > 0.0f)) {
            return 180.0;
        }
        const float c = std::clamp(glm::dot(a, b) / (la * lb), -1.0f, 1.0f);
        return static_cast<double>(glm::degrees(std::acos(c)));
    };
    CameraOffset offset;
    offset.degrees =
        std::max({angle(from.target - from.eye, to.target - to.eye),
                  angle(from.eye - from.target, to.eye - from.target), angle(from.up, to.up)});
    const float before = glm::length(from.eye - from.target);
    const float after = glm::length(to.eye - from.target);
    offset.dolly =
        before > 0.0f && after > 0.0f
            ? std::abs(std::log(static_cast<double>(after) / static_cast<double>(before)))
            : std::numeric_limits<double>::infinity();
    offset.sameFov = std::abs(from.fovDeg - to.fovDeg) <= 1e-3f;
    if (!std::isfinite(offset.degrees)) {
        offset.degrees = 180.0;
    }
    return offset;
}

FrameReprojector::FrameReprojector(ResourceManager& resources)
    : mResources(resources) {}

FrameReprojector::~FrameReprojector() = default;

std::vector<std::uint16_t> FrameReprojector::encodeDepth(const gl::Texture& linearDepth,
                                                         Extent size, const Camera& camera) {
    const RenderTarget& codes =
        targetOf(mCodes, {{TextureFormat::R16}, std::nullopt, 1.0f}, size, "reproject/depth-codes");
    const gl::Program& program = mResources.program("composite/depth_encode", ENCODE);
    codes.bindForDrawing();
    glDisable(GL_SCISSOR_TEST);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_BLEND);
    glDisable(GL_CULL_FACE);
    glProgramUniform1f(program.id(), ENCODE_DISTANCE, DepthCode::distanceOf(camera));
    glBindTextureUnit(0, linearDepth.id());
    glUseProgram(program.id());
    drawFullscreenTriangle(mResources);
    glUseProgram(0);
    std::vector<std::uint16_t> out(static_cast<std::size_t>(size.width) *
                                   static_cast<std::size_t>(size.height));
    glPixelStorei(GL_PACK_ALIGNMENT, 2);
    glGetTextureImage(codes.colour(0).id(), 0, GL_RED, GL_UNSIGNED_SHORT,
                      static_cast<GLsizei>(out.size() * sizeof(std::uint16_t)), out.data());
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    return out;
}

Reprojected FrameReprojector::reproject(const ReprojectionSource& source, const Camera& camera,
                                        Extent size, const ReprojectionOptions& options) {
    camera.validate();
    source.camera.validate();
    if (source.colour.empty() || source.colour.format != PixelFormat::RGBA8) {
        throw ConfigError("a reprojection needs the source frame's RGBA8 colour");
    }
    if (source.depthSize.empty() ||
        source.depth.size() != static_cast<std::size_t>(source.depthSize.width) *
                                   static_cast<std::size_t>(source.depthSize.height)) {
        throw ConfigError("the source frame's depth has " + std::to_string(source.depth.size()) +
                          " codes, not " + std::to_string(source.depthSize.width) + "x" +
                          std::to_string(source.depthSize.height));
    }
    if (size.empty()) {
        throw ConfigError("a reprojection needs a frame size of at least 1x1");
    }
    if (options.gridStepPx < 1 || options.gridStepPx > 16 || !(options.tear > 0.0f) ||
        options.fillRadiusPx < 0 || options.fillRadiusPx > 64) {
        throw ConfigError("reprojection options out of range: grid step 1..16 pixels, tear > 0, "
                          "fill radius 0..64 pixels");
    }
    const Extent colourSize{source.colour.width, source.colour.height};

    // The source, uploaded: the colour as stored (the shader flips a
    // top-down one), the codes bottom-up as read back.
    textureOf(mColour, mColourSize, GL_RGBA8, colourSize, GL_LINEAR);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glPixelStorei(GL_UNPACK_ROW_LENGTH, static_cast<GLint>(source.colour.stride / 4));
    glTextureSubImage2D(mColour.id(), 0, 0, 0, colourSize.width, colourSize.height, GL_RGBA,
                        GL_UNSIGNED_BYTE, source.colour.data);
    glPixelStorei(GL_UNPACK_ROW_LENGTH, 0);
    textureOf(mDepth, mDepthSize, GL_R16, source.depthSize, GL_NEAREST);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 2);
    glTextureSubImage2D(mDepth.id(), 0, 0, 0, source.depthSize.width, source.depthSize.height,
                        GL_RED, GL_UNSIGNED_SHORT, source.depth.data());
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);

    const float aspect = static_cast<float>(size.width) / static_cast<float>(size.height);
    const glm::mat4 viewProjection =
        infiniteReversedZ(glm::radians(camera.fovDeg), aspect,
                          DepthCode::MIN_RATIO * std::max(DepthCode::distanceOf(camera), 1e-6f)) *
        camera.view();
    const glm::mat4 eyeToWorld = glm::inverse(source.camera.view());
    // What every program of the warp reads (shaders/composite/reproject.glsl).
    const auto common = [&](GLuint p) {
        glProgramUniform2i(p, WARP_COLOUR_SIZE, colourSize.width, colourSize.height);
        glProgramUniform2i(p, WARP_DEPTH_SIZE, source.depthSize.width, source.depthSize.height);
        glProgramUniformMatrix4fv(p, WARP_EYE_TO_WORLD, 1, GL_FALSE, glm::value_ptr(eyeToWorld));
        const glm::vec2 sourceTan = tangents(source.camera, colourSize);
        glProgramUniform2f(p, WARP_SOURCE_TAN, sourceTan.x, sourceTan.y);
        glProgramUniform1f(p, WARP_SOURCE_DISTANCE, DepthCode::distanceOf(source.camera));
        glProgramUniformMatrix4fv(p, WARP_VIEW_PROJECTION, 1, GL_FALSE,
                                  glm::value_ptr(viewProjection));
        glProgramUniform1i(p, WARP_COLOUR_TOP_DOWN, source.colour.rowOrder == RowOrder::TopDown);
    };
    glBindTextureUnit(0, mColour.id());
    glBindTextureUnit(1, mDepth.id());
    GLuint covered = 0; // RGBA8, alpha 1 where a source pixel landed
    GLuint nearest = 0; // what the fill reads as depth
    const bool splatting = options.method == WarpMethod::Splat;
    if (!splatting) {
        // The source as a mesh, nearest in front (reversed Z).
        const RenderTarget& warp =
            targetOf(mSplat, {{TextureFormat::RGBA8}, TextureFormat::Depth32F, 1.0f}, size,
                     "reproject/warp");
        const gl::Program& mesh = mResources.program("composite/reproject", WARP);
        const gl::Program& points = mResources.program("composite/reproject_points", WARP_POINTS);
        const int step = options.gridStepPx;
        // Vertices on the edges and every `step` pixel centres between them.
        const glm::ivec2 grid{(colourSize.width - 1) / step + 2,
                              (colourSize.height - 1) / step + 2};
        common(mesh.id());
        common(points.id());
        glProgramUniform1i(mesh.id(), WARP_GRID_STEP, step);
        glProgramUniform1f(mesh.id(), WARP_TEAR, options.tear);
        glProgramUniform2i(mesh.id(), WARP_GRID, grid.x, grid.y);
        const ReversedZScope reversed;
        warp.bindForDrawing();
        glDisable(GL_SCISSOR_TEST);
        glDisable(GL_BLEND);
        glDisable(GL_CULL_FACE);
        const GLfloat nothing[4] = {0.0f, 0.0f, 0.0f, 0.0f};
        glClearBufferfv(GL_COLOR, 0, nothing);
        const GLfloat farthest = 0.0f;
        glClearBufferfv(GL_DEPTH, 0, &farthest);
        glEnable(GL_DEPTH_TEST);
        glDepthFunc(GL_GEQUAL); // the background lies at 0, the cleared value
        glDepthMask(GL_TRUE);
        if (!mMesh) {
            mMesh = gl::VertexArray();
        }
        glBindVertexArray(mMesh.id());
        if (options.pixelPoints) {
            glUseProgram(points.id());
            glDrawArrays(GL_POINTS, 0, colourSize.width * colourSize.height);
        }
        glUseProgram(mesh.id());
        glDrawArrays(GL_TRIANGLES, 0, 6 * (grid.x - 1) * (grid.y - 1));
        glUseProgram(0);
        glBindVertexArray(0);
        glDisable(GL_DEPTH_TEST);
        glDepthFunc(GL_LESS);
        covered = warp.colour(0).id();
        nearest = warp.depth().id();
    } else {
        // One compute invocation per source pixel: the nearest key per
        // target pixel first, then the colour of the point that won it.
        textureOf(mKeys, mKeysSize, GL_R32UI, size, GL_NEAREST);
        textureOf(mSplatColour, mSplatColourSize, GL_RGBA8, size, GL_NEAREST);
        const GLuint clear[4] = {0, 0, 0, 0};
        glClearTexImage(mKeys.id(), 0, GL_RED_INTEGER, GL_UNSIGNED_INT, clear);
        glClearTexImage(mSplatColour.id(), 0, GL_RGBA, GL_UNSIGNED_BYTE, clear);
        const float focal = static_cast<float>(size.height) / (2.0f * tangents(camera, size).y);
        const float sourceFocal =
            static_cast<float>(colourSize.height) / (2.0f * tangents(source.camera, colourSize).y);
        const glm::mat4 view = camera.view();
        const GLuint groups[2] = {static_cast<GLuint>((colourSize.width + 7) / 8),
                                  static_cast<GLuint>((colourSize.height + 7) / 8)};
        glBindImageTexture(0, mKeys.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32UI);
        glBindImageTexture(1, mSplatColour.id(), 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA8);
        for (const ProgramDesc* pass : {&SPLAT_NEAREST, &SPLAT_COLOUR}) {
            const gl::Program& program =
                mResources.program(pass == &SPLAT_NEAREST ? "composite/reproject_splat/nearest"
                                                          : "composite/reproject_splat/colour",
                                   *pass);
            common(program.id());
            glProgramUniform1f(program.id(), SPLAT_POINT_SCALE, focal / sourceFocal);
            glProgramUniformMatrix4fv(program.id(), SPLAT_VIEW, 1, GL_FALSE, glm::value_ptr(view));
            glUseProgram(program.id());
            glDispatchCompute(groups[0], groups[1], 1);
            glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_TEXTURE_FETCH_BARRIER_BIT);
        }
        glUseProgram(0);
        glBindImageTexture(0, 0, 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32UI);
        glBindImageTexture(1, 0, 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA8);
        covered = mSplatColour.id();
        nearest = mKeys.id();
    }

    // Fill: each uncovered pixel takes its farthest covered neighbour, and
    // is counted.
    const RenderTarget& out =
        targetOf(mOut, {{TextureFormat::RGBA8}, std::nullopt, 1.0f}, size, "reproject/out");
    const gl::Program& fill = splatting
                                  ? mResources.program("composite/reproject_fill/keys", FILL_KEYS)
                                  : mResources.program("composite/reproject_fill", FILL);
    if (!mHoles) {
        mHoles = gl::Buffer();
        glNamedBufferStorage(mHoles.id(), 2 * sizeof(GLuint), nullptr,
                             GL_DYNAMIC_STORAGE_BIT | GL_MAP_READ_BIT);
    }
    const GLuint zero[2] = {0, 0};
    glNamedBufferSubData(mHoles.id(), 0, sizeof zero, zero);
    glBindBufferBase(GL_ATOMIC_COUNTER_BUFFER, 0, mHoles.id());
    out.bindForDrawing();
    glProgramUniform1i(fill.id(), FILL_RADIUS, options.fillRadiusPx);
    glBindTextureUnit(0, covered);
    glBindTextureUnit(1, nearest);
    glUseProgram(fill.id());
    drawFullscreenTriangle(mResources);
    glUseProgram(0);
    glBindBufferBase(GL_ATOMIC_COUNTER_BUFFER, 0, 0);
    glMemoryBarrier(GL_ATOMIC_COUNTER_BARRIER_BIT | GL_BUFFER_UPDATE_BARRIER_BIT);
    GLuint holes[2] = {0, 0}; // every hole, those filled from geometry
    glGetNamedBufferSubData(mHoles.id(), 0, sizeof holes, holes);

    const double pixels = static_cast<double>(size.width) * static_cast<double>(size.height);
    Reprojected result;
    result.target = &out;
    result.holeFraction = static_cast<double>(holes[0]) / pixels;
    result.inventedFraction = static_cast<double>(holes[1]) / pixels;
    return result;
}

} // namespace marion
