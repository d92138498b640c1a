// The frame graph with a recording backend and no GL (Filament's
// SimplePassCulling): what runs, in which order, with which textures.
#include <marion/gl/FrameGraph.h>

#include <gtest/gtest.h>

#include <cstdint>
#include <map>

namespace marion {
namespace {

class RecordingBackend final : public FrameGraphBackend {
public:
    std::uint32_t acquire(const FrameTextureDesc& desc) override {
        auto& free = mFree[key(desc)];
        std::uint32_t texture = 0;
        if (free.empty()) {
            texture = ++mMade;
        } else {
            texture = free.back();
            free.pop_back();
        }
        log.push_back("acquire " + std::to_string(texture));
        ++live;
        peakLive = std::max(peakLive, live);
        return texture;
    }
    void release(std::uint32_t texture, const FrameTextureDesc& desc) override {
        mFree[key(desc)].push_back(texture);
        log.push_back("release " + std::to_string(texture));
        --live;
    }
    void bindTargets(std::span<const std::uint32_t> colour, std::uint32_t depth, Extent size,
                     PixelRect area) override {
        bound.push_back(
            {std::vector<std::uint32_t>(colour.begin(), colour.end()), depth, size, area});
    }
    void beginPass(std::size_t ordinal) override {
        log.push_back("begin " + std::to_string(ordinal));
    }
    void endPass(std::size_t ordinal) override { log.push_back("end " + std::to_string(ordinal)); }
    double passMilliseconds(std::size_t ordinal) override {
        return 1.0 + static_cast<double>(ordinal);
    }

    struct Binding {
        std::vector<std::uint32_t> colour;
        std::uint32_t depth;
        Extent size;
        PixelRect area;
    };
    std::vector<std::string> log;
    std::vector<Binding> bound;
    int live = 0;
    int peakLive = 0;
    [[nodiscard]] std::uint32_t made() const { return mMade; }

private:
    static std::string key(const FrameTextureDesc& d) {
        return std::to_string(d.size.width) + "x" + std::to_string(d.size.height) + "/" +
               std::to_string(static_cast<int>(d.format));
    }
    std::map<std::string, std::vector<std::uint32_t>> mFree;
    std::uint32_t mMade = 100;
};

const FrameTextureDesc COLOUR{{64, 32}, TextureFormat::RGBA16F};

// Adds a pass that reads `inputs` and creates one output; records that it ran.
FrameResource addStep(FrameGraph& graph, const std::string& name, std::vector<FrameResource> inputs,
                      std::vector<std::string>& ran, const std::string& layer = "",
                      const std::string& effect = "") {
    FrameResource output;
    graph.addPass({name, layer, effect}, [&, name, inputs](FrameGraph::Builder& builder) {
        for (const FrameResource input : inputs) {
            builder.read(input);
        }
        output = builder.create(name + ".out", COLOUR);
        return [&ran, name, output](const FrameGraph::Resources& resources) {
            resources.bindTargets({output});
            ran.push_back(name);
        };
    });
    return output;
}

void addOutput(FrameGraph& graph, FrameResource input, std::vector<std::string>& ran) {
    const FrameResource target = graph.importTexture("output", {{64, 32}, TextureFormat::RGBA8}, 7);
    graph.addPass({"present", "", ""}, [&, input, target](FrameGraph::Builder& builder) {
        builder.read(input);
        builder.write(target);
        return [&ran](const FrameGraph::Resources&) {
            ran.push_back("present");
        };
    });
}

TEST(FrameGraphTest, PassesWhoseOutputNobodyReadsAreCulled) {
    FrameGraph graph;
    std::vector<std::string> ran;
    const FrameResource nucleus = addStep(graph, "nucleus", {}, ran, "nucleus");
    const FrameResource fog =
        addStep(graph, "fog", {nucleus}, ran, "", "fog"); // effect computed ...
    (void)fog;                                            // ... but never read
    const FrameResource unused = addStep(graph, "mitochondria.impostors", {}, ran, "mitochondria");
    (void)addStep(graph, "mitochondria.blur", {unused}, ran,
                  "mitochondria"); // a chain nobody reads
    const FrameResource composite = addStep(graph, "composite", {nucleus}, ran);
    addOutput(graph, composite, ran);
    graph.compile();
    RecordingBackend backend;
    graph.execute(backend);
    EXPECT_EQ(ran, (std::vector<std::string>{"nucleus", "composite", "present"}));
    EXPECT_EQ(graph.culledPasses(),
              (std::vector<std::string>{"fog", "mitochondria.impostors", "mitochondria.blur"}));
    const auto executed = graph.executedPasses(backend);
    ASSERT_EQ(executed.size(), 3u);
    EXPECT_EQ(executed[0].info.layer, "nucleus");
    EXPECT_EQ(executed[2].info.name, "present");
    EXPECT_DOUBLE_EQ(executed[1].gpuMs, 2.0);
}

TEST(FrameGraphTest, SideEffectsRunEvenWhenUnread) {
    FrameGraph graph;
    std::vector<std::string> ran;
    graph.addPass({"readback", "", ""}, [&](FrameGraph::Builder& builder) {
        builder.sideEffect();
        return [&ran](const FrameGraph::Resources&) {
            ran.push_back("readback");
        };
    });
    graph.addPass({"does-nothing", "", ""}, [&](FrameGraph::Builder&) {
        return [&ran](const FrameGraph::Resources&) {
            ran.push_back("does-nothing");
        };
    });
    graph.compile();
    RecordingBackend backend;
    graph.execute(backend);
    EXPECT_EQ(ran, std::vector<std::string>{"readback"});
}

TEST(FrameGraphTest, TransientTexturesLiveFromFirstToLastUseAndAreReused) {
    FrameGraph graph;
    std::vector<std::string> ran;
    // a -> b -> c -> d -> out: each texture dies after its reader, so two
    // textures of one description suffice for the whole chain.
    FrameResource r = addStep(graph, "a", {}, ran);
    r = addStep(graph, "b", {r}, ran);
    r = addStep(graph, "c", {r}, ran);
    r = addStep(graph, "d", {r}, ran);
    addOutput(graph, r, ran);
    graph.compile();
    RecordingBackend backend;
    graph.execute(backend);
    EXPECT_EQ(backend.peakLive, 2);
    EXPECT_EQ(backend.made(), 102u) << "two textures made, then reused";
    EXPECT_EQ(backend.live, 0) << "everything is released by the end";
    // The texture of pass a's output is acquired before pass a begins.
    EXPECT_EQ(backend.log[0], "acquire 101");
    EXPECT_EQ(backend.log[1], "begin 0");
    ASSERT_EQ(backend.bound.size(), 4u);
    EXPECT_EQ(backend.bound[0].size, (Extent{64, 32}));
}

TEST(FrameGraphTest, EveryTargetIsBoundWithTheRenderAreaCutToIt) {
    for (const bool withArea : {false, true}) {
        FrameGraph graph;
        std::vector<std::string> ran;
        FrameResource r = addStep(graph, "a", {}, ran);
        addOutput(graph, addStep(graph, "b", {r}, ran), ran);
        if (withArea) {
            // Reaches past the 64x32 targets on the right and at the top.
            graph.setRenderArea({10, 5, 100, 100});
        }
        graph.compile();
        RecordingBackend backend;
        graph.execute(backend);
        ASSERT_EQ(backend.bound.size(), 2u) << "a and b; the output step binds nothing";
        for (const auto& binding : backend.bound) {
            EXPECT_EQ(binding.area,
                      withArea ? (PixelRect{10, 5, 54, 27}) : (PixelRect{0, 0, 64, 32}));
        }
    }
}

TEST(PixelRectTest, UniteHoldsBothAndIgnoresEmptyRectangles) {
    EXPECT_EQ(unite({1, 2, 3, 4}, {10, 0, 2, 2}), (PixelRect{1, 0, 11, 6}));
    EXPECT_EQ(unite({}, {10, 0, 2, 2}), (PixelRect{10, 0, 2, 2}));
    EXPECT_EQ(unite({5, 5, 0, 9}, {1, 1, 1, 1}), (PixelRect{1, 1, 1, 1})) << "zero width is empty";
    EXPECT_TRUE(unite({}, {}).empty());
}

TEST(PixelRectTest, GrowStaysWithinTheTargetAndCannotOverflow) {
    EXPECT_EQ(grow({10, 10, 5, 5}, 3, {100, 100}), (PixelRect{7, 7, 11, 11}));
    EXPECT_EQ(grow({1, 98, 5, 5}, 3, {100, 100}), (PixelRect{0, 95, 9, 5}));
    EXPECT_EQ(grow({0, 0, 1, 1}, INT32_MAX, {640, 480}), (PixelRect{0, 0, 640, 480}));
    EXPECT_EQ(grow({INT32_MAX - 1, 0, INT32_MAX, 1}, INT32_MAX, {640, 480}),
              (PixelRect{0, 0, 640, 480}));
    EXPECT_TRUE(grow({200, 200, 5, 5}, 2, {100, 100}).empty()) << "wholly outside";
    EXPECT_TRUE(grow({}, 10, {100, 100}).empty()) << "nothing grows from nothing";
    EXPECT_EQ(grow({10, 10, 5, 5}, -4, {100, 100}), (PixelRect{10, 10, 5, 5}))
        << "a negative margin is none";
}

TEST(FrameGraphTest, ImportedTargetsAreNeverAcquiredOrReleased) {
    FrameGraph graph;
    std::vector<std::string> ran;
    addOutput(graph, addStep(graph, "layer", {}, ran), ran);
    graph.compile();
    RecordingBackend backend;
    graph.execute(backend);
    for (const std::string& line : backend.log) {
        EXPECT_NE(line, "acquire 7");
        EXPECT_NE(line, "release 7");
    }
}

TEST(FrameGraphTest, WritingIntoAnExistingResourceKeepsBothWriters) {
    FrameGraph graph;
    std::vector<std::string> ran;
    const FrameResource base = addStep(graph, "clear", {}, ran);
    graph.addPass({"blend-on-top", "membrane", ""}, [&](FrameGraph::Builder& builder) {
        builder.write(base);
        return [&ran](const FrameGraph::Resources&) {
            ran.push_back("blend-on-top");
        };
    });
    addOutput(graph, base, ran);
    graph.compile();
    RecordingBackend backend;
    graph.execute(backend);
    EXPECT_EQ(ran, (std::vector<std::string>{"clear", "blend-on-top", "present"}));
}

TEST(FrameGraphTest, GraphvizShowsCulledPassesDashed) {
    FrameGraph graph;
    std::vector<std::string> ran;
    (void)addStep(graph, "orphan", {}, ran);
    addOutput(graph, addStep(graph, "kept", {}, ran), ran);
    graph.compile();
    const std::string dot = graph.graphviz();
    EXPECT_NE(dot.find("label=\"orphan\",style=dashed"), std::string::npos) << dot;
    EXPECT_NE(dot.find("label=\"kept\"]"), std::string::npos) << dot;
    EXPECT_NE(dot.find("peripheries=2"), std::string::npos) << "imported outputs stand out";
}

TEST(FrameGraphDeathTest, ReadingWhatNothingWroteIsABug) {
    EXPECT_DEATH(
        {
            FrameGraph graph;
            FrameResource nowhere{0};
            graph.addPass({"writer", "", ""}, [&](FrameGraph::Builder& builder) {
                nowhere = builder.create("t", COLOUR);
                return FrameGraph::Execute{};
            });
            FrameGraph other;
            other.addPass({"reader", "", ""}, [&](FrameGraph::Builder& builder) {
                builder.read(nowhere);
                return FrameGraph::Execute{};
            });
        },
        "invalid resource|read before");
}

} // namespace
} // namespace marion
