// The raw-data layer: the GPU copy of a volume (normalisation, paged upload,
// the 3D texture limit) and the ray cast (coverage and depth of an opaque
// box, anisotropic voxel positions, step convergence, window/level, voxel
// types, degenerate views, determinism).
#include "GlTest.h"
#include "LayerTestHarness.h"
#include "SyntheticVolume.h"

#include <marion/core/Error.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/GpuVolume.h>
#include <marion/render/VolumeRenderer.h>

#include <glm/geometric.hpp>
#include <glm/mat4x4.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <iostream>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

namespace marion {
namespace {

using GpuVolumeGLTest = test::GLTest;
using VolumeRendererGLTest = test::GLTest;

// The texels of `volume`'s texture as T (GL_RED), x fastest.
template <class T> std::vector<T> readTexels(const GpuVolume& volume, GLenum type) {
    const glm::ivec3 dims = volume.dims();
    std::vector<T> texels(static_cast<std::size_t>(dims.x) * static_cast<std::size_t>(dims.y) *
                          static_cast<std::size_t>(dims.z));
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glGetTextureImage(volume.texture().id(), 0, GL_RED, type,
                      static_cast<GLsizei>(texels.size() * sizeof(T)), texels.data());
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    return texels;
}

template <class T> Volume filledVolume(glm::ivec3 dims, glm::vec3 voxelSizeUm, T value) {
    Volume volume(dims, VoxelTypeOf<T>::value, voxelSizeUm);
    auto& voxels = volume.voxels<T>();
    std::fill(voxels.begin(), voxels.end(), value);
    return volume;
}

TEST_F(GpuVolumeGLTest, UInt8IsNormalisedToItsValueRange) {
    Volume volume({4, 3, 2}, VoxelType::UInt8, {0.5f, 0.5f, 2.0f}, {1.0f, 2.0f, 3.0f});
    auto& voxels = volume.voxels<std::uint8_t>();
    std::fill(voxels.begin(), voxels.end(), std::uint8_t{105});
    voxels[0] = 10;
    voxels[5] = 200;
    const GpuVolume gpu(volume);
    EXPECT_EQ(gpu.valueRange().min, 10.0);
    EXPECT_EQ(gpu.valueRange().max, 200.0);
    EXPECT_EQ(gpu.type(), VoxelType::UInt8);
    EXPECT_EQ(gpu.byteSize(), 24u);
    const auto texels = readTexels<std::uint8_t>(gpu, GL_UNSIGNED_BYTE);
    EXPECT_EQ(texels[0], 0);
    EXPECT_EQ(texels[5], 255);
    EXPECT_EQ(texels[1], 128) << "(105 - 10) / 190 of 255, rounded";
    // Voxel centres from the origin, half a voxel beyond them.
    EXPECT_EQ(gpu.boxMinUm(), glm::vec3(0.75f, 1.75f, 2.0f));
    EXPECT_EQ(gpu.boxMaxUm(), glm::vec3(2.75f, 3.25f, 6.0f));
}

TEST_F(GpuVolumeGLTest, UInt16FullRangeIsExactAcrossPagesAndSlabs) {
    // 5.4 MB: two 4 MiB pages whose boundary falls inside slice 23, and two
    // upload slabs of 23 slices, so neither lines up with the other.
    Volume volume({300, 300, 30}, VoxelType::UInt16, {0.1f, 0.1f, 0.3f});
    auto& voxels = volume.voxels<std::uint16_t>();
    ASSERT_GT(voxels.blockCount(), 1u);
    for (std::size_t i = 0; i < voxels.size(); ++i) {
        voxels[i] = static_cast<std::uint16_t>((i * 2654435761u) >> 7);
    }
    voxels[17] = 0;
    voxels[voxels.size() - 3] = 65535;
    const GpuVolume gpu(volume);
    EXPECT_EQ(gpu.valueRange().min, 0.0);
    EXPECT_EQ(gpu.valueRange().max, 65535.0);
    const auto texels = readTexels<std::uint16_t>(gpu, GL_UNSIGNED_SHORT);
    std::size_t mismatches = 0;
    for (std::size_t i = 0; i < texels.size(); ++i) {
        mismatches += texels[i] != voxels[i] ? 1u : 0u;
    }
    EXPECT_EQ(mismatches, 0u) << "the full 16-bit range is stored as it is";
}

TEST_F(GpuVolumeGLTest, FloatIsNormalisedAndNonFiniteValuesAreClamped) {
    Volume volume({6, 1, 1}, VoxelType::Float32);
    auto& voxels = volume.voxels<float>();
    const float values[] = {-3.0f,
                            5.0f,
                            1.0f,
                            std::numeric_limits<float>::quiet_NaN(),
                            std::numeric_limits<float>::infinity(),
                            -std::numeric_limits<float>::infinity()};
    std::copy(std::begin(values), std::end(values), voxels.begin());
    const GpuVolume gpu(volume);
    EXPECT_EQ(gpu.valueRange().min, -3.0) << "the range is that of the finite values";
    EXPECT_EQ(gpu.valueRange().max, 5.0);
    const auto texels = readTexels<float>(gpu, GL_FLOAT);
    EXPECT_EQ(texels, (std::vector<float>{0.0f, 1.0f, 0.5f, 0.0f, 1.0f, 0.0f}));
}

TEST_F(GpuVolumeGLTest, ConstantVolumesReadOneOrZero) {
    const GpuVolume bright(filledVolume<std::uint8_t>({3, 3, 3}, glm::vec3(1.0f), 200));
    EXPECT_EQ(bright.valueRange().min, 0.0);
    EXPECT_EQ(bright.valueRange().max, 200.0);
    EXPECT_EQ(readTexels<std::uint8_t>(bright, GL_UNSIGNED_BYTE)[13], 255);
    const GpuVolume empty(filledVolume<std::uint16_t>({3, 3, 3}, glm::vec3(1.0f), 0));
    EXPECT_EQ(empty.valueRange().max, 1.0);
    EXPECT_EQ(readTexels<std::uint16_t>(empty, GL_UNSIGNED_SHORT)[13], 0);
    const GpuVolume negative(filledVolume<float>({2, 2, 2}, glm::vec3(1.0f), -4.0f));
    EXPECT_EQ(readTexels<float>(negative, GL_FLOAT)[0], 0.0f);
}

TEST_F(GpuVolumeGLTest, AVolumeAboveTheTextureLimitIsAClearGlError) {
    try {
        GpuVolume::checkTextureLimit({4097, 12, 7}, 4096, "nucleus_dna");
        FAIL() << "no GlError";
    } catch (const GlError& error) {
        const std::string message = error.what();
        EXPECT_NE(message.find("nucleus_dna"), std::string::npos) << message;
        EXPECT_NE(message.find("4097 x 12 x 7"), std::string::npos) << message;
        EXPECT_NE(message.find("4096"), std::string::npos) << message;
        EXPECT_NE(message.find("GL_MAX_3D_TEXTURE_SIZE"), std::string::npos) << message;
    }
    EXPECT_NO_THROW(GpuVolume::checkTextureLimit({4096, 4096, 4096}, 4096, ""));

    // The device's own limit, one voxel past it along z (a few KiB of data).
    GLint limit = 0;
    glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &limit);
    ASSERT_GT(limit, 0);
    Volume tooDeep({1, 1, limit + 1}, VoxelType::UInt8);
    tooDeep.setName("deep");
    EXPECT_THROW(GpuVolume{tooDeep}, GlError);
}

TEST_F(GpuVolumeGLTest, TheRendererShowsAVolumeAboveTheLimitResampledToFit) {
    GLint limit = 0;
    glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &limit);
    ASSERT_GT(limit, 1);
    Volume tooDeep({1, 1, limit + 1}, VoxelType::UInt8, {1.0f, 1.0f, 0.5f});
    tooDeep.setName("deep");
    tooDeep.voxels<std::uint8_t>()[static_cast<std::size_t>(limit)] = 200;
    ResourceManager resources(projectShaders());
    FrameGraph graph;
    const LayerFrame frame{FrameView{}, {8, 8}, resources};
    EXPECT_NO_THROW((void)VolumeRenderer::addPasses(graph, frame, "dna", "deep", tooDeep, {}));
    const auto& gpu = resources.dataset<GpuVolume>("volume/deep");
    EXPECT_LE(gpu.dims().z, limit);
    EXPECT_GE(gpu.dims().z, limit - 1);
    EXPECT_EQ(gpu.dims().x, 1);
    // The extent is kept: the box still spans the stack's depth.
    EXPECT_NEAR(gpu.boxMaxUm().z - gpu.boxMinUm().z, 0.5f * static_cast<float>(limit + 1),
                0.5f * 2.0f + 1e-3f);
}

// --- the ray cast -----------------------------------------------------------

struct VolumeRender {
    test::LayerRender layer;
    std::vector<float> colour; // premultiplied RGBA, row 0 at the top
    Extent size;
    [[nodiscard]] glm::vec4 colourAt(int x, int y) const {
        const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(size.width) +
                               static_cast<std::size_t>(x)) *
                              4;
        return {colour[i], colour[i + 1], colour[i + 2], colour[i + 3]};
    }
    [[nodiscard]] double raycastMs() const {
        for (const auto& pass : layer.passes) {
            if (pass.info.name == "dna.raycast") {
                return pass.gpuMs;
            }
        }
        return -1.0;
    }
};

// Renders `volume` as layer "dna" and reads back its colour besides the
// harness's image and depth.
VolumeRender renderVolume(ResourceManager& resources, Extent size, const FrameView& view,
                          const Volume& volume, const VolumeStyle& style,
                          const std::string& key = "test") {
    VolumeRender result;
    result.size = size;
    result.layer =
        test::renderLayer(resources, size, view, [&](FrameGraph& graph, const LayerFrame& frame) {
            const LayerOutput output =
                VolumeRenderer::addPasses(graph, frame, "dna", key, volume, style);
            graph.addPass({"test.read-colour", "", ""}, [&](FrameGraph::Builder& builder) {
                builder.read(output.colour);
                builder.sideEffect();
                return [&result, colour = output.colour, size](const FrameGraph::Resources& r) {
                    result.colour = test::readTexels(r.texture(colour), size, 4);
                };
            });
            return output;
        });
    return result;
}

glm::vec3 boxCentre(const Volume& volume) {
    return volume.originUm() + 0.5f * glm::vec3(volume.dims() - 1) * volume.voxelSizeUm();
}

FrameView viewOf(const Camera& camera, Extent size, const Volume& volume) {
    return makeReversedZFrameView(camera,
                                  static_cast<float>(size.width) / static_cast<float>(size.height),
                                  boxCentre(volume), 0.5f * glm::length(volume.sizeUm()));
}

// Where `p` lands on an image of `size`, in pixels from the top left.
glm::vec2 toPixel(const FrameView& view, Extent size, glm::vec3 p) {
    const glm::vec4 clip = view.projection * view.view * glm::vec4(p, 1.0f);
    const glm::vec2 ndc = glm::vec2(clip) / clip.w;
    return {(ndc.x * 0.5f + 0.5f) * static_cast<float>(size.width),
            (0.5f - ndc.y * 0.5f) * static_cast<float>(size.height)};
}

bool allFinite(const VolumeRender& render) {
    const bool colour = std::all_of(render.colour.begin(), render.colour.end(),
                                    [](float v) { return std::isfinite(v) && v >= 0.0f; });
    const bool depth = std::all_of(render.layer.depth.begin(), render.layer.depth.end(),
                                   [](float d) { return std::isfinite(d) && d > 0.0f; });
    return colour && depth;
}

std::size_t coveredPixels(const VolumeRender& render) {
    std::size_t covered = 0;
    for (std::size_t i = 3; i < render.colour.size(); i += 4) {
        covered += render.colour[i] > 0.0f ? 1u : 0u;
    }
    return covered;
}

// Mean and largest absolute difference of the 8-bit images, per channel.
struct ImageDifference {
    double mean = 0.0;
    int max = 0;
};
ImageDifference difference(const Image& a, const Image& b) {
    ImageDifference d;
    std::size_t count = 0;
    for (int y = 0; y < a.height(); ++y) {
        for (int x = 0; x < a.width(); ++x) {
            for (int c = 0; c < 3; ++c) {
                const int delta = std::abs(int{a.view().pixel(x, y)[c]} - b.view().pixel(x, y)[c]);
                d.mean += delta;
                d.max = std::max(d.max, delta);
                ++count;
            }
        }
    }
    d.mean /= static_cast<double>(count);
    return d;
}

// A box of constant bright voxels seen face on from +z: 3.2 x 2.4 x 3.2 µm
// of anisotropic voxels, its front face 8 µm from the eye.
struct FacingBox {
    Volume volume = filledVolume<std::uint8_t>({32, 24, 8}, {0.1f, 0.1f, 0.4f}, 200);
    Camera camera;
    FacingBox() {
        volume.setOriginUm({1.0f, 2.0f, 3.0f});
        const glm::vec3 centre = boxCentre(volume);
        camera.eye = {centre.x, centre.y, 6.0f + 8.0f}; // box max z: 3 + 7.5 * 0.4
        camera.target = centre;
    }
};

// Checks that `render` of FacingBox is opaque where the front face projects
// and empty elsewhere, with the depth of the front face within one step.
void expectOpaqueFacingBox(const VolumeRender& render, const FrameView& view, float stepUm) {
    const Volume& volume = FacingBox().volume;
    const glm::vec3 low = volume.originUm() - 0.5f * volume.voxelSizeUm();
    const glm::vec3 high =
        volume.originUm() + (glm::vec3(volume.dims()) - 0.5f) * volume.voxelSizeUm();
    const glm::vec2 a = toPixel(view, render.size, {low.x, low.y, high.z});
    const glm::vec2 b = toPixel(view, render.size, {high.x, high.y, high.z});
    const glm::vec2 lo = glm::min(a, b);
    const glm::vec2 hi = glm::max(a, b);
    std::size_t inside = 0;
    std::size_t outside = 0;
    for (int y = 0; y < render.size.height; ++y) {
        for (int x = 0; x < render.size.width; ++x) {
            const glm::vec2 p(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f);
            const float alpha = render.colourAt(x, y).a;
            const float depth = render.layer.depthAt(x, y);
            if (glm::all(glm::greaterThan(p, lo + 1.0f)) && glm::all(glm::lessThan(p, hi - 1.0f))) {
                ++inside;
                ASSERT_GE(alpha, 0.99f) << "pixel " << x << "," << y;
                // Off-axis rays meet the face farther away, but their linear
                // depth is still the face's: 8 µm along the view axis.
                ASSERT_GE(depth, 8.0f - 1e-3f) << "pixel " << x << "," << y;
                ASSERT_LE(depth, 8.0f + stepUm + 1e-3f) << "pixel " << x << "," << y;
            } else if (!(glm::all(glm::greaterThan(p, lo - 1.0f)) &&
                         glm::all(glm::lessThan(p, hi + 1.0f)))) {
                ++outside;
                ASSERT_EQ(alpha, 0.0f) << "pixel " << x << "," << y;
                ASSERT_EQ(depth, EMPTY_DEPTH) << "pixel " << x << "," << y;
            }
        }
    }
    EXPECT_GT(inside, 500u);
    EXPECT_GT(outside, 500u);
}

TEST_F(VolumeRendererGLTest, ConstantVolumeIsOpaqueOverItsBoxAtTheFrontFaceDepth) {
    ResourceManager resources(projectShaders());
    const FacingBox box;
    const Extent size{96, 96};
    const FrameView view = viewOf(box.camera, size, box.volume);
    VolumeStyle style; // level 0.5, window 1: the constant volume's 1 is t = 1
    style.stepUm = 0.1f;
    const auto render = renderVolume(resources, size, view, box.volume, style);
    expectOpaqueFacingBox(render, view, style.stepUm);
    EXPECT_TRUE(render.layer.ran("dna.raycast"));
    ASSERT_FALSE(render.layer.passes.empty());
    EXPECT_EQ(render.layer.passes.front().info.layer, "dna");
}

TEST_F(VolumeRendererGLTest, ExtremeDepthRangeKeepsCoverageAndDepth) {
    ResourceManager resources(projectShaders());
    const FacingBox box;
    const Extent size{96, 96};
    const FrameView view = makeReversedZFrameView(box.camera, 1.0f, DepthRange{1e-4f, 1e6f});
    VolumeStyle style;
    style.stepUm = 0.1f;
    expectOpaqueFacingBox(renderVolume(resources, size, view, box.volume, style), view,
                          style.stepUm);
}

// The eye-space cosine between the view axis and the ray through the centre
// of pixel (x, y): a ray that has travelled s µm is s * cos deeper.
float rayCosine(const FrameView& view, Extent size, int x, int y) {
    const glm::vec2 ndc(
        (static_cast<float>(x) + 0.5f) / static_cast<float>(size.width) * 2.0f - 1.0f,
        1.0f - (static_cast<float>(y) + 0.5f) / static_cast<float>(size.height) * 2.0f);
    const glm::vec4 p = glm::inverse(view.projection) * glm::vec4(ndc, 0.5f, 1.0f);
    return -glm::normalize(glm::vec3(p) / p.w).z;
}

// The pixels whose rays cross FacingBox's whole depth, from its front face
// to its back face (the back face's projection less a pixel).
std::vector<glm::ivec2> throughPixels(const FrameView& view, Extent size) {
    const Volume& volume = FacingBox().volume;
    const glm::vec3 low = volume.originUm() - 0.5f * volume.voxelSizeUm();
    const glm::vec3 high =
        volume.originUm() + (glm::vec3(volume.dims()) - 0.5f) * volume.voxelSizeUm();
    const glm::vec2 a = toPixel(view, size, low);
    const glm::vec2 b = toPixel(view, size, {high.x, high.y, low.z});
    const glm::vec2 lo = glm::min(a, b) + 1.0f;
    const glm::vec2 hi = glm::max(a, b) - 1.0f;
    std::vector<glm::ivec2> pixels;
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            const glm::vec2 p(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f);
            if (glm::all(glm::greaterThan(p, lo)) && glm::all(glm::lessThan(p, hi))) {
                pixels.emplace_back(x, y);
            }
        }
    }
    return pixels;
}

// FacingBox as a partly transparent slab: opacity per µm `a` of material
// at windowed intensity 1 (VolumeStyle::opacity), 3.2 µm thick, front face at
// linear depth 8 µm. Emission-absorption gives alpha 1 - (1 - a)^s after s µm.
constexpr float SLAB_OPACITY = 0.3f;
constexpr float SLAB_FRONT_UM = 8.0f;
constexpr float SLAB_THICKNESS_UM = 3.2f;

TEST_F(VolumeRendererGLTest, DepthOfASlabIsWhereAnalyticOpacityCrossesTheThreshold) {
    ResourceManager resources(projectShaders());
    const FacingBox box;
    const Extent size{96, 96};
    const FrameView view = viewOf(box.camera, size, box.volume);
    const auto pixels = throughPixels(view, size);
    ASSERT_GT(pixels.size(), 500u);
    VolumeStyle style;
    style.opacity = SLAB_OPACITY;
    style.stepUm = 0.1f;
    for (const float threshold : {0.25f, 0.5f, 0.6f}) {
        style.surfaceThreshold = threshold;
        const auto render = renderVolume(resources, size, view, box.volume, style);
        // 1 - (1 - a)^s = threshold at s = ln(1 - threshold) / ln(1 - a).
        const float crossingUm = std::log(1.0f - threshold) / std::log(1.0f - SLAB_OPACITY);
        ASSERT_LT(crossingUm, SLAB_THICKNESS_UM);
        for (const glm::ivec2 p : pixels) {
            const float cosine = rayCosine(view, size, p.x, p.y);
            const float expected = SLAB_FRONT_UM + crossingUm * cosine;
            // Opacity grows a step at a time and the first sample is
            // jittered within a step: the crossing is within one step.
            ASSERT_NEAR(render.layer.depthAt(p.x, p.y), expected, style.stepUm * cosine + 1e-3f)
                << "threshold " << threshold << ", pixel " << p.x << "," << p.y;
        }
    }
    // A threshold above what the whole slab accumulates (0.68) is never
    // crossed: the layer shows, but sorts behind everything.
    style.surfaceThreshold = 0.9f;
    const auto never = renderVolume(resources, size, view, box.volume, style);
    for (const glm::ivec2 p : pixels) {
        ASSERT_GT(never.colourAt(p.x, p.y).a, 0.6f);
        ASSERT_EQ(never.layer.depthAt(p.x, p.y), EMPTY_DEPTH);
    }
}

TEST_F(VolumeRendererGLTest, OpacityCorrectionKeepsAlphaWhenTheStepHalves) {
    ResourceManager resources(projectShaders());
    const FacingBox box;
    const Extent size{96, 96};
    const FrameView view = viewOf(box.camera, size, box.volume);
    const auto pixels = throughPixels(view, size);
    ASSERT_GT(pixels.size(), 500u);
    VolumeStyle style;
    style.opacity = SLAB_OPACITY;
    std::vector<float> previous;
    for (const float step : {0.4f, 0.2f, 0.1f, 0.05f}) {
        style.stepUm = step;
        const auto render = renderVolume(resources, size, view, box.volume, style);
        std::vector<float> alphas;
        double meanError = 0.0;
        for (const glm::ivec2 p : pixels) {
            const float alpha = render.colourAt(p.x, p.y).a;
            const float pathUm = SLAB_THICKNESS_UM / rayCosine(view, size, p.x, p.y);
            const float expected = 1.0f - std::pow(1.0f - SLAB_OPACITY, pathUm);
            // The samples cover the path to within one step, so alpha is
            // within one step's opacity of the transmittance left (plus
            // RGBA16F rounding).
            const float oneStep = (1.0f - expected) * (1.0f - std::pow(1.0f - SLAB_OPACITY, step));
            ASSERT_NEAR(alpha, expected, oneStep + 2e-3f)
                << "step " << step << ", pixel " << p.x << "," << p.y;
            meanError += static_cast<double>(alpha - expected);
            alphas.push_back(alpha);
        }
        meanError /= static_cast<double>(pixels.size());
        // The jitter spreads the sample count's rounding over pixels, so it
        // cancels on average.
        EXPECT_LT(std::abs(meanError), 0.01) << "step " << step;
        if (!previous.empty()) {
            double meanChange = 0.0;
            for (std::size_t i = 0; i < alphas.size(); ++i) {
                meanChange += static_cast<double>(std::abs(alphas[i] - previous[i]));
            }
            meanChange /= static_cast<double>(alphas.size());
            std::cout << "[ step     ] " << 2.0f * step << " -> " << step
                      << " um: mean |delta alpha| " << meanChange << "\n";
            EXPECT_LT(meanChange, 0.02) << "halving the step from " << 2.0f * step;
        }
        previous = std::move(alphas);
    }
}

TEST_F(VolumeRendererGLTest, IntensitiesBelowTheWindowShowOnlyBackground) {
    ResourceManager resources(projectShaders());
    // Left half of x at 80, right half at 240 (of 0..240 with one black
    // voxel in a corner): normalised 1/3 and 1.
    Volume volume({24, 16, 16}, VoxelType::UInt8, {0.2f, 0.2f, 0.3f});
    auto& voxels = volume.voxels<std::uint8_t>();
    for (int z = 0; z < 16; ++z) {
        for (int y = 0; y < 16; ++y) {
            for (int x = 0; x < 24; ++x) {
                voxels[volume.index(x, y, z)] = x < 12 ? 80 : 240;
            }
        }
    }
    voxels[volume.index(0, 0, 0)] = 0;
    Camera camera;
    camera.target = boxCentre(volume);
    camera.eye = camera.target + glm::vec3(0.0f, 0.0f, 10.0f);
    const Extent size{64, 64};
    const FrameView view = viewOf(camera, size, volume);
    VolumeStyle style;
    style.level = 0.7f; // window [0.5, 0.9]: 1/3 is below it, 1 above
    style.window = 0.4f;
    const auto render = renderVolume(resources, size, view, volume, style);
    const glm::vec3 centre = boxCentre(volume);
    const glm::vec2 low = toPixel(view, size, centre - glm::vec3(1.2f, 0.0f, 0.0f));
    const glm::vec2 high = toPixel(view, size, centre + glm::vec3(1.2f, 0.0f, 0.0f));
    const auto lx = static_cast<int>(low.x);
    const auto ly = static_cast<int>(low.y);
    const auto hx = static_cast<int>(high.x);
    const auto hy = static_cast<int>(high.y);
    EXPECT_EQ(render.colourAt(lx, ly), glm::vec4(0.0f));
    EXPECT_EQ(render.layer.depthAt(lx, ly), EMPTY_DEPTH);
    const ImageView image = render.layer.image.view();
    EXPECT_EQ(std::memcmp(image.pixel(lx, ly), image.pixel(0, 0), 4), 0)
        << "the pixel through dim voxels only is the background";
    EXPECT_GE(render.colourAt(hx, hy).a, 0.99f);
    EXPECT_NE(render.layer.depthAt(hx, hy), EMPTY_DEPTH);
}

TEST_F(VolumeRendererGLTest, OneVoxelVolumeIsACubeAndAnAllZeroVolumeIsEmpty) {
    ResourceManager resources(projectShaders());
    const Extent size{48, 48};
    Camera camera;
    camera.target = glm::vec3(0.0f);
    camera.eye = {0.0f, 0.0f, 5.0f};
    VolumeStyle style;
    style.stepUm = 0.2f; // above the 1/8-voxel minimum of a 1 µm voxel
    for (const VoxelType type : {VoxelType::UInt8, VoxelType::UInt16, VoxelType::Float32}) {
        // One 1 µm voxel centred on the origin: the box [-0.5, 0.5]^3.
        Volume voxel({1, 1, 1}, type);
        voxel.visit([](auto& voxels) { voxels[0] = 7; });
        const FrameView view = viewOf(camera, size, voxel);
        const auto render = renderVolume(resources, size, view, voxel, style,
                                         std::string("one-") + voxelTypeName(type));
        EXPECT_TRUE(allFinite(render)) << voxelTypeName(type);
        EXPECT_GE(render.colourAt(24, 24).a, 0.99f) << voxelTypeName(type);
        EXPECT_GE(render.layer.depthAt(24, 24), 4.5f - 1e-3f);
        EXPECT_LE(render.layer.depthAt(24, 24), 4.5f + style.stepUm + 1e-3f);
        EXPECT_EQ(render.colourAt(2, 2).a, 0.0f) << "outside the cube";
        EXPECT_GT(coveredPixels(render), 100u);
        EXPECT_LT(coveredPixels(render), static_cast<std::size_t>(size.width * size.height));
    }
    const Volume zero({8, 8, 8}, VoxelType::UInt16, {0.3f, 0.3f, 0.3f});
    camera.target = boxCentre(zero);
    camera.eye = camera.target + glm::vec3(2.0f, -3.0f, 5.0f);
    const auto empty = renderVolume(resources, size, viewOf(camera, size, zero), zero, {}, "zero");
    EXPECT_TRUE(allFinite(empty));
    EXPECT_EQ(coveredPixels(empty), 0u);
    EXPECT_TRUE(std::all_of(empty.layer.depth.begin(), empty.layer.depth.end(),
                            [](float d) { return d == EMPTY_DEPTH; }));
    const ImageView image = empty.layer.image.view();
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            ASSERT_EQ(std::memcmp(image.pixel(x, y), image.pixel(0, 0), 4), 0);
        }
    }
}

TEST_F(VolumeRendererGLTest, EyeInsideTheVolumeGivesFiniteOutput) {
    ResourceManager resources(projectShaders());
    const Volume blobs = test::makeBlobVolume();
    Camera camera;
    camera.eye = boxCentre(blobs);
    camera.target = camera.eye + glm::vec3(1.0f, 0.2f, 0.1f);
    camera.fovDeg = 90.0f;
    const Extent size{64, 48};
    const FrameView view = viewOf(camera, size, blobs);
    ASSERT_LT(glm::length(camera.eye - boxCentre(blobs)), 1e-3f);
    const auto render = renderVolume(resources, size, view, blobs, {});
    EXPECT_TRUE(allFinite(render));
    EXPECT_GT(coveredPixels(render), 0u);

    // A faint constant fog around the eye covers every pixel; nothing is
    // nearer than the near plane.
    const Volume fog = filledVolume<std::uint8_t>({20, 20, 20}, {0.2f, 0.2f, 0.4f}, 50);
    camera.eye = boxCentre(fog);
    camera.target = camera.eye + glm::vec3(1.0f, 0.2f, 0.1f);
    const FrameView fogView = viewOf(camera, size, fog);
    VolumeStyle style;
    style.opacity = 0.8f;
    const auto inFog = renderVolume(resources, size, fogView, fog, style, "fog");
    EXPECT_TRUE(allFinite(inFog));
    EXPECT_EQ(coveredPixels(inFog), static_cast<std::size_t>(size.width * size.height));
    for (const float depth : inFog.layer.depth) {
        ASSERT_GE(depth, fogView.depth.nearPlane);
        ASSERT_LT(depth, 4.0f) << "opacity 0.8 per µm crosses 0.5 within half a µm";
    }
}

TEST_F(VolumeRendererGLTest, BrightClusterShowsWhereItProjectsWithAnisotropicVoxels) {
    ResourceManager resources(projectShaders());
    Volume volume({64, 64, 16}, VoxelType::UInt8, {0.05f, 0.05f, 0.3f}, {-1.0f, 0.5f, 2.0f});
    auto& voxels = volume.voxels<std::uint8_t>();
    for (int z = 10; z <= 11; ++z) {
        for (int y = 16; y <= 20; ++y) {
            for (int x = 42; x <= 46; ++x) {
                voxels[volume.index(x, y, z)] = 255;
            }
        }
    }
    // Voxel (44, 18, 10.5): z is 3.15 µm above the origin, not 0.525 µm as
    // isotropic voxels of the xy size would put it.
    const glm::vec3 cluster =
        volume.originUm() + glm::vec3(44.0f, 18.0f, 10.5f) * volume.voxelSizeUm();
    Camera camera;
    camera.target = boxCentre(volume);
    camera.eye = camera.target + glm::vec3(4.0f, -5.0f, 7.0f);
    const Extent size{128, 128};
    const FrameView view = viewOf(camera, size, volume);
    VolumeStyle style;
    style.level = 0.5f;
    style.window = 0.2f;
    style.stepUm = 0.02f;
    const auto render = renderVolume(resources, size, view, volume, style);

    glm::dvec2 centroid(0.0);
    double weight = 0.0;
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            const auto alpha = static_cast<double>(render.colourAt(x, y).a);
            centroid += alpha * glm::dvec2(x + 0.5, y + 0.5);
            weight += alpha;
        }
    }
    ASSERT_GT(weight, 4.0) << "the cluster covers a few pixels";
    centroid /= weight;
    const glm::vec2 expected = toPixel(view, size, cluster);
    EXPECT_NEAR(centroid.x, expected.x, 1.0);
    EXPECT_NEAR(centroid.y, expected.y, 1.0);
    const int px = static_cast<int>(expected.x);
    const int py = static_cast<int>(expected.y);
    const float clusterDepth = -(view.view * glm::vec4(cluster, 1.0f)).z;
    EXPECT_NEAR(render.layer.depthAt(px, py), clusterDepth, 0.5f)
        << "the cluster's front is at most its 0.6 µm thickness before its centre";
}

TEST_F(VolumeRendererGLTest, HalvingTheStepConverges) {
    ResourceManager resources(projectShaders());
    const Volume blobs = test::makeBlobVolume();
    Camera camera;
    camera.target = boxCentre(blobs);
    camera.eye = camera.target + glm::vec3(9.0f, -7.0f, 14.0f);
    const Extent size{128, 128};
    const FrameView view = viewOf(camera, size, blobs);
    VolumeStyle style;
    style.level = 0.55f;
    style.window = 0.6f;
    std::vector<VolumeRender> renders;
    for (const float step : {0.4f, 0.2f, 0.1f, 0.05f}) {
        style.stepUm = step;
        renders.push_back(renderVolume(resources, size, view, blobs, style));
    }
    std::vector<ImageDifference> differences;
    for (std::size_t i = 1; i < renders.size(); ++i) {
        differences.push_back(difference(renders[i - 1].layer.image, renders[i].layer.image));
    }
    const char* names[] = {"0.4 -> 0.2", "0.2 -> 0.1", "0.1 -> 0.05"};
    for (std::size_t i = 0; i < differences.size(); ++i) {
        std::cout << "[ step     ] " << names[i] << " um: mean |delta| " << differences[i].mean
                  << " max " << differences[i].max << " of 255; raycast " << renders[i].raycastMs()
                  << " -> " << renders[i + 1].raycastMs() << " GPU ms (128x128)\n";
    }
    EXPECT_LT(differences[2].mean, differences[1].mean) << "the change shrinks as the step halves";
    EXPECT_LT(differences[1].mean, differences[0].mean);
    // Tolerance: at 0.1 µm (one voxel in xy, 0.4 in z) the image is within
    // half a grey level on average of the image at half the step.
    EXPECT_LT(differences[2].mean, 0.5);
    EXPECT_LE(differences[2].max, 16);
}

TEST_F(VolumeRendererGLTest, WindowAboveTheDataShowsOnlyBackground) {
    ResourceManager resources(projectShaders());
    const Volume blobs = test::makeBlobVolume();
    Camera camera;
    camera.target = boxCentre(blobs);
    camera.eye = camera.target + glm::vec3(9.0f, -7.0f, 14.0f);
    const Extent size{64, 64};
    const FrameView view = viewOf(camera, size, blobs);
    VolumeStyle style;
    style.level = 1.3f; // window [1.05, 1.55]: above every normalised value
    style.window = 0.5f;
    const auto render = renderVolume(resources, size, view, blobs, style);
    EXPECT_EQ(coveredPixels(render), 0u);
    EXPECT_TRUE(
        std::all_of(render.colour.begin(), render.colour.end(), [](float v) { return v == 0.0f; }));
    EXPECT_TRUE(std::all_of(render.layer.depth.begin(), render.layer.depth.end(),
                            [](float d) { return d == EMPTY_DEPTH; }));
    const std::uint8_t* background = render.layer.image.view().pixel(0, 0);
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            ASSERT_EQ(std::memcmp(render.layer.image.view().pixel(x, y), background, 3), 0);
        }
    }
}

TEST_F(VolumeRendererGLTest, UInt8UInt16AndFloatVolumesRenderAlike) {
    ResourceManager resources(projectShaders());
    const glm::ivec3 dims{16, 16, 16};
    const glm::vec3 voxel{0.2f, 0.2f, 0.3f};
    // The left half of x dark, the right half at the type's top (or, for
    // floats, at an arbitrary range's top).
    const auto halves = [&](VoxelType type, double low, double high) {
        Volume volume(dims, type, voxel);
        volume.visit([&](auto& voxels) {
            using T = typename std::decay_t<decltype(voxels)>::value_type;
            for (int z = 0; z < dims.z; ++z) {
                for (int y = 0; y < dims.y; ++y) {
                    for (int x = 0; x < dims.x; ++x) {
                        voxels[volume.index(x, y, z)] = static_cast<T>(x < 8 ? low : high);
                    }
                }
            }
        });
        return volume;
    };
    const Volume bytes = halves(VoxelType::UInt8, 0.0, 255.0);
    const Volume shorts = halves(VoxelType::UInt16, 0.0, 65535.0);
    const Volume floats = halves(VoxelType::Float32, -2.5, 7.0);
    Camera camera;
    camera.target = boxCentre(bytes);
    camera.eye = camera.target + glm::vec3(0.0f, 0.0f, 10.0f);
    const Extent size{64, 64};
    const FrameView view = viewOf(camera, size, bytes);
    VolumeStyle style;
    style.stepUm = 0.05f;
    const auto a = renderVolume(resources, size, view, bytes, style, "u8");
    const auto b = renderVolume(resources, size, view, shorts, style, "u16");
    const auto c = renderVolume(resources, size, view, floats, style, "f32");
    EXPECT_LE(difference(a.layer.image, b.layer.image).max, 2);
    EXPECT_LE(difference(a.layer.image, c.layer.image).max, 2);
    // A quarter of the way across the box: only dark voxels; three quarters:
    // bright ones.
    const glm::vec3 centre = boxCentre(bytes);
    const glm::vec2 dark = toPixel(view, size, centre - glm::vec3(0.8f, 0.0f, 0.0f));
    const glm::vec2 bright = toPixel(view, size, centre + glm::vec3(0.8f, 0.0f, 0.0f));
    for (const VolumeRender* render : {&a, &b, &c}) {
        EXPECT_EQ(render->colourAt(static_cast<int>(dark.x), static_cast<int>(dark.y)).a, 0.0f);
        EXPECT_GE(render->colourAt(static_cast<int>(bright.x), static_cast<int>(bright.y)).a,
                  0.99f);
    }
}

TEST_F(VolumeRendererGLTest, ExtremeAspectRatiosGiveFiniteOutput) {
    ResourceManager resources(projectShaders());
    const Volume blobs = test::makeBlobVolume();
    Camera camera;
    camera.target = boxCentre(blobs);
    camera.eye = camera.target + glm::vec3(9.0f, -7.0f, 14.0f);
    for (const Extent size : {Extent{1, 4096}, Extent{4096, 1}}) {
        const auto render = renderVolume(resources, size, viewOf(camera, size, blobs), blobs, {});
        EXPECT_TRUE(allFinite(render)) << size.width << "x" << size.height;
        EXPECT_GT(coveredPixels(render), 0u) << size.width << "x" << size.height;
    }
}

TEST_F(VolumeRendererGLTest, SameRequestTwiceGivesIdenticalBytesAndOneGpuCopy) {
    const Volume blobs = test::makeBlobVolume();
    Camera camera;
    camera.target = boxCentre(blobs);
    camera.eye = camera.target + glm::vec3(-6.0f, 8.0f, 11.0f);
    const Extent size{80, 60};
    const FrameView view = viewOf(camera, size, blobs);
    ResourceManager resources(projectShaders());
    const auto first = renderVolume(resources, size, view, blobs, {});
    const std::size_t datasets = resources.counts().datasets;
    const auto second = renderVolume(resources, size, view, blobs, {});
    EXPECT_EQ(resources.counts().datasets, datasets) << "the GPU copy is made once per key";
    ResourceManager fresh(projectShaders());
    const auto third = renderVolume(fresh, size, view, blobs, {});
    for (const VolumeRender* other : {&second, &third}) {
        EXPECT_EQ(std::memcmp(first.layer.image.view().pixel(0, 0),
                              other->layer.image.view().pixel(0, 0),
                              static_cast<std::size_t>(size.width * size.height) * 4),
                  0);
        EXPECT_EQ(std::memcmp(first.layer.depth.data(), other->layer.depth.data(),
                              first.layer.depth.size() * sizeof(float)),
                  0);
        EXPECT_EQ(std::memcmp(first.colour.data(), other->colour.data(),
                              first.colour.size() * sizeof(float)),
                  0);
    }
    (void)renderVolume(resources, size, view, blobs, {}, "another-key");
    EXPECT_EQ(resources.counts().datasets, datasets + 1);
}

TEST_F(VolumeRendererGLTest, TinyAndInvalidStepsAreClamped) {
    ResourceManager resources(projectShaders());
    const Volume blobs = test::makeBlobVolume({48, 40, 20}, {0.2f, 0.2f, 0.5f});
    Camera camera;
    camera.target = boxCentre(blobs);
    camera.eye = camera.target + glm::vec3(9.0f, -7.0f, 14.0f);
    const Extent size{48, 48};
    const FrameView view = viewOf(camera, size, blobs);
    VolumeStyle style;
    style.stepUm = VolumeRenderer::MIN_STEP_VOXELS * 0.2f;
    const auto atMinimum = renderVolume(resources, size, view, blobs, style);
    style.stepUm = 1e-9f;
    const auto tiny = renderVolume(resources, size, view, blobs, style);
    EXPECT_EQ(tiny.colour, atMinimum.colour) << "a step below 1/8 voxel is the 1/8 voxel step";
    style.stepUm = VolumeStyle{}.stepUm;
    const auto byDefault = renderVolume(resources, size, view, blobs, style);
    for (const float invalid : {0.0f, -1.0f, std::numeric_limits<float>::quiet_NaN()}) {
        style.stepUm = invalid;
        EXPECT_EQ(renderVolume(resources, size, view, blobs, style).colour, byDefault.colour)
            << invalid;
    }
}

TEST_F(VolumeRendererGLTest, DepthIsWhereOpacityCrossesTheSurfaceThreshold) {
    ResourceManager resources(projectShaders());
    const Volume blobs = test::makeBlobVolume();
    Camera camera;
    camera.target = boxCentre(blobs);
    camera.eye = camera.target + glm::vec3(9.0f, -7.0f, 14.0f);
    const Extent size{64, 64};
    const FrameView view = viewOf(camera, size, blobs);
    VolumeStyle style;
    style.opacity = 0.5f;
    style.surfaceThreshold = 0.2f;
    const auto shallow = renderVolume(resources, size, view, blobs, style);
    style.surfaceThreshold = 0.8f;
    const auto deep = renderVolume(resources, size, view, blobs, style);
    EXPECT_EQ(shallow.colour, deep.colour) << "the threshold changes the depth only";
    std::size_t shallowHits = 0;
    std::size_t deepHits = 0;
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            const float alpha = shallow.colourAt(x, y).a; // RGBA16F: about 3 digits
            const float d0 = shallow.layer.depthAt(x, y);
            const float d1 = deep.layer.depthAt(x, y);
            if (alpha > 0.21f) {
                ASSERT_NE(d0, EMPTY_DEPTH) << x << "," << y;
            }
            if (alpha < 0.19f) {
                ASSERT_EQ(d0, EMPTY_DEPTH) << x << "," << y;
            }
            if (d1 != EMPTY_DEPTH) {
                ASSERT_NE(d0, EMPTY_DEPTH);
                ASSERT_GE(d1, d0) << "more opacity lies deeper, " << x << "," << y;
                ++deepHits;
            }
            shallowHits += d0 != EMPTY_DEPTH ? 1u : 0u;
        }
    }
    EXPECT_GT(deepHits, 50u);
    EXPECT_GT(shallowHits, deepHits);
}

} // namespace
} // namespace marion
