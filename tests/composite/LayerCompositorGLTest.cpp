// The order-independent compositor (paper §5.3) against a CPU reference:
// for every layer count it may be given, random layers per pixel (empty
// ones, ties in depth, covered pixels without a depth) sort far to near,
// stably, and blend with premultiplied "over"; the depth handed to the
// effects is the nearest one opaque enough.
#include "GlTest.h"
#include "LayerTestHarness.h"

#include <marion/composite/LayerCompositor.h>
#include <marion/gl/GlFrameGraphBackend.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/ResourceManager.h>
#include <marion/gl/ReversedZ.h>
#include <marion/render/LayerPasses.h>

#include <glm/vec4.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numeric>
#include <random>
#include <string>
#include <vector>

namespace marion {
namespace {

using LayerCompositorGLTest = test::GLTest;

constexpr Extent SIZE{64, 32};
constexpr std::size_t PIXELS = static_cast<std::size_t>(SIZE.width) * SIZE.height;
constexpr float DEPTH_ALPHA = 0.2f; // shaders/composite/layers.frag

struct Layer {
    std::vector<float> colour = std::vector<float>(PIXELS * 4); // premultiplied RGBA
    std::vector<float> depth = std::vector<float>(PIXELS, EMPTY_DEPTH);
};

struct Composited {
    std::vector<float> colour = std::vector<float>(PIXELS * 4);
    std::vector<float> depth = std::vector<float>(PIXELS);
};

// Random layers whose values half floats hold exactly. A quarter of each
// layer's pixels are empty (alpha 0, some with colour, which must not
// count); depths come from four values, so ties are common; a few covered
// pixels have no depth (EMPTY_DEPTH) and sort behind everything.
std::vector<Layer> randomLayers(std::size_t count, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> eighths(1, 8);
    std::uniform_int_distribution<int> kind(0, 15);
    const float depths[4] = {2.0f, 3.5f, 7.0f, 11.0f};
    std::vector<Layer> layers(count);
    for (Layer& layer : layers) {
        for (std::size_t p = 0; p < PIXELS; ++p) {
            const int k = kind(rng);
            float* c = layer.colour.data() + p * 4;
            if (k < 4) {
                c[0] = k == 0 ? 0.5f : 0.0f; // colour without coverage
                c[1] = c[2] = c[3] = 0.0f;
                continue;
            }
            const float alpha = static_cast<float>(eighths(rng)) / 8.0f;
            for (int i = 0; i < 3; ++i) {
                c[i] = alpha * static_cast<float>(eighths(rng)) / 8.0f;
            }
            c[3] = alpha;
            layer.depth[p] = k == 4 ? EMPTY_DEPTH : depths[k % 4];
        }
    }
    return layers;
}

// The CPU reference: a stable sort far to near of the covered fragments.
Composited reference(const std::vector<Layer>& layers) {
    Composited out;
    for (std::size_t p = 0; p < PIXELS; ++p) {
        std::vector<std::size_t> order;
        for (std::size_t i = 0; i < layers.size(); ++i) {
            if (layers[i].colour[p * 4 + 3] > 0.0f) {
                order.push_back(i);
            }
        }
        std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
            return layers[a].depth[p] > layers[b].depth[p];
        });
        glm::vec4 result(0.0f);
        float nearest = EMPTY_DEPTH;
        for (const std::size_t i : order) {
            const float* c = layers[i].colour.data() + p * 4;
            const glm::vec4 fragment(c[0], c[1], c[2], c[3]);
            result = fragment + (1.0f - fragment.a) * result;
            if (fragment.a >= DEPTH_ALPHA) {
                nearest = std::min(nearest, layers[i].depth[p]);
            }
        }
        std::copy_n(&result[0], 4, out.colour.data() + p * 4);
        out.depth[p] = nearest;
    }
    return out;
}

Composited composite(ResourceManager& resources, const std::vector<Layer>& layers) {
    FrameGraph graph;
    std::vector<LayerOutput> inputs;
    for (std::size_t i = 0; i < layers.size(); ++i) {
        const std::string name = "layer" + std::to_string(i);
        inputs.push_back({test::addUploadPass(graph, name + ".colour",
                                              {SIZE, TextureFormat::RGBA16F}, layers[i].colour),
                          test::addUploadPass(graph, name + ".depth", {SIZE, TextureFormat::R32F},
                                              layers[i].depth)});
    }
    const LayerOutput result = LayerCompositor::addPass(graph, resources, SIZE, inputs);
    Composited out;
    graph.addPass({"test.read", "", ""}, [&](FrameGraph::Builder& builder) {
        builder.read(result.colour);
        builder.read(result.depth);
        builder.sideEffect();
        return [&out, result](const FrameGraph::Resources& r) {
            out.colour = test::readTexels(r.texture(result.colour), SIZE, 4);
            out.depth = test::readTexels(r.texture(result.depth), SIZE, 1);
        };
    });
    graph.compile();
    GlFrameGraphBackend backend;
    const ReversedZScope reversed;
    graph.execute(backend);
    return out;
}

TEST_F(LayerCompositorGLTest, EveryLayerCountSortsStablyFarToNearAndBlendsOver) {
    ResourceManager resources(projectShaders());
    for (std::size_t count = 0; count <= LayerCompositor::MAX_LAYERS; ++count) {
        const std::vector<Layer> layers = randomLayers(count, 1000u + static_cast<unsigned>(count));
        const Composited expected = reference(layers);
        const Composited actual = composite(resources, layers);
        int wrong = 0;
        for (std::size_t p = 0; p < PIXELS; ++p) {
            bool same = actual.depth[p] == expected.depth[p];
            for (std::size_t c = 0; c < 4; ++c) {
                // The RGBA16F output rounds to 11 significant bits.
                same = same &&
                       std::abs(actual.colour[p * 4 + c] - expected.colour[p * 4 + c]) <= 1.0e-3f;
            }
            if (!same && ++wrong <= 3) {
                ADD_FAILURE() << count << " layers, pixel " << p << ": colour ("
                              << actual.colour[p * 4] << ", " << actual.colour[p * 4 + 1] << ", "
                              << actual.colour[p * 4 + 2] << ", " << actual.colour[p * 4 + 3]
                              << ") depth " << actual.depth[p] << ", expected ("
                              << expected.colour[p * 4] << ", " << expected.colour[p * 4 + 1]
                              << ", " << expected.colour[p * 4 + 2] << ", "
                              << expected.colour[p * 4 + 3] << ") depth " << expected.depth[p];
            }
        }
        EXPECT_EQ(wrong, 0) << count << " layers";
    }
}

// Ties decide by layer order alone: two opaque-ish layers at one depth,
// swapped, give the two different "over"s.
TEST_F(LayerCompositorGLTest, EqualDepthsKeepLayerOrder) {
    ResourceManager resources(projectShaders());
    std::vector<Layer> layers(2);
    for (std::size_t p = 0; p < PIXELS; ++p) {
        const float red[4] = {0.5f, 0.0f, 0.0f, 0.5f};
        const float blue[4] = {0.0f, 0.0f, 0.5f, 0.5f};
        std::copy_n(red, 4, layers[0].colour.data() + p * 4);
        std::copy_n(blue, 4, layers[1].colour.data() + p * 4);
        layers[0].depth[p] = layers[1].depth[p] = 5.0f;
    }
    const Composited redFirst = composite(resources, layers);
    std::swap(layers[0], layers[1]);
    const Composited blueFirst = composite(resources, layers);
    // The later layer is blended over the earlier one.
    EXPECT_NEAR(redFirst.colour[0], 0.25f, 1.0e-3f);
    EXPECT_NEAR(redFirst.colour[2], 0.5f, 1.0e-3f);
    EXPECT_NEAR(blueFirst.colour[0], 0.5f, 1.0e-3f);
    EXPECT_NEAR(blueFirst.colour[2], 0.25f, 1.0e-3f);
}

} // namespace
} // namespace marion
