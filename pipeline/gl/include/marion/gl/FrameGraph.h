#pragma once
// A frame as a graph of passes that declare what they read and write
// (Filament's FrameGraph). compile() counts references backwards from the
// side effects (the frame's output) and culls every pass whose results nobody
// consumes, so a hidden layer or an effect at strength 0 costs nothing: it is
// simply not added, or its output is not read. Transient textures are
// acquired just before their first use and released after their last, from
// the backend's pool. The graph itself knows no GL: a backend does the
// allocation, target binding and timing (GlFrameGraphBackend, or a recording
// fake in tests).
//
// A frame may have a render area (setRenderArea()): the pixels where any of
// its layers can show, which is often a small part of the frame. Every pass
// then draws only inside it, clears included (the backend scissors the
// targets), and pixels outside it are never written: so no pass may read
// there, and the pass that presents the frame fills the rest with the
// background. Without one the area is every target's whole size.

#include <marion/core/Export.h>
#include <marion/gl/RenderTarget.h>

#include <cstdint>
#include <functional>
#include <initializer_list>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace marion {

struct FrameTextureDesc {
    Extent size;
    TextureFormat format = TextureFormat::RGBA8;
    [[nodiscard]] bool operator==(const FrameTextureDesc&) const = default;
};

// A texture in the graph. Default-constructed handles are invalid.
struct FrameResource {
    std::uint32_t index = UINT32_MAX;
    [[nodiscard]] bool valid() const noexcept { return index != UINT32_MAX; }
    [[nodiscard]] bool operator==(const FrameResource&) const = default;
};

// What a pass is, for culling reports and the per-frame pass list: the
// layer and effect it belongs to, or empty for none.
struct PassInfo {
    std::string name;
    std::string layer;
    std::string effect;
};

// The allocation, binding and timing side of a frame graph.
class MARION_EXPORT FrameGraphBackend {
public:
    virtual ~FrameGraphBackend();
    FrameGraphBackend() = default;
    FrameGraphBackend(const FrameGraphBackend&) = delete;
    FrameGraphBackend& operator=(const FrameGraphBackend&) = delete;
    FrameGraphBackend(FrameGraphBackend&&) = delete;
    FrameGraphBackend& operator=(FrameGraphBackend&&) = delete;

    // A texture of `desc` for the frame (from a pool); returns its name.
    virtual std::uint32_t acquire(const FrameTextureDesc& desc) = 0;
    // Gives a texture back to the pool; later passes may reuse it.
    virtual void release(std::uint32_t texture, const FrameTextureDesc& desc) = 0;
    // Makes `colour` (in order) and `depth` (0 for none) the draw targets,
    // with the viewport set to `size` and drawing (clears too) limited to
    // `area`, which lies within `size`.
    virtual void bindTargets(std::span<const std::uint32_t> colour, std::uint32_t depth,
                             Extent size, PixelRect area) = 0;
    // Brackets the execution of executed pass `ordinal` (for timer queries).
    virtual void beginPass(std::size_t ordinal) = 0;
    virtual void endPass(std::size_t ordinal) = 0;
    // GPU milliseconds of executed pass `ordinal`, or a negative number when
    // the backend does not time or the driver's timer is unusable. May wait
    // for the GPU.
    [[nodiscard]] virtual double passMilliseconds(std::size_t ordinal) = 0;
};

class MARION_EXPORT FrameGraph {
public:
    // Handed to a pass's setup: declares what the pass reads and writes.
    class MARION_EXPORT Builder {
    public:
        // A new transient texture this pass writes.
        [[nodiscard]] FrameResource create(std::string name, const FrameTextureDesc& desc);
        // Declares a read of `resource` (written by an earlier pass).
        FrameResource read(FrameResource resource);
        // Declares a write into an existing resource (blending onto it, or an
        // imported target): the pass now produces it.
        FrameResource write(FrameResource resource);
        // The pass runs whether or not its outputs are read (read-back, output).
        void sideEffect();

    private:
        friend class FrameGraph;
        Builder(FrameGraph& graph, std::size_t pass)
            : mGraph(graph)
            , mPass(pass) {}
        FrameGraph& mGraph;
        std::size_t mPass;
    };

    // Handed to a pass's execution: the textures behind its resources.
    class MARION_EXPORT Resources {
    public:
        [[nodiscard]] std::uint32_t texture(FrameResource resource) const;
        [[nodiscard]] const FrameTextureDesc& desc(FrameResource resource) const;
        // Binds `colour` and `depth` (invalid: none) as the draw targets,
        // sized to the first of them and limited to the render area. Every
        // resource must be one this pass writes.
        void bindTargets(std::initializer_list<FrameResource> colour,
                         FrameResource depth = {}) const;
        // The frame's render area on a target of `size`: where this pass may
        // draw and read (the whole target when the frame has none).
        [[nodiscard]] PixelRect renderArea(Extent size) const;

    private:
        friend class FrameGraph;
        Resources(const FrameGraph& graph, std::size_t pass, FrameGraphBackend& backend)
            : mGraph(graph)
            , mPass(pass)
            , mBackend(backend) {}
        const FrameGraph& mGraph;
        std::size_t mPass;
        FrameGraphBackend& mBackend;
    };

    using Execute = std::function<void(const Resources&)>;
    using Setup = std::function<Execute(Builder&)>;

    struct ExecutedPass {
        PassInfo info;
        double gpuMs = -1.0;
    };

    // An external texture (the frame's output). Passes that write it are
    // side effects; it is never acquired or released.
    [[nodiscard]] FrameResource importTexture(std::string name, const FrameTextureDesc& desc,
                                              std::uint32_t texture);
    // Adds a pass: `setup` declares its resources now and returns what runs
    // at execute() if the pass survives culling.
    void addPass(PassInfo info, const Setup& setup);

    // Limits every pass to `area` (see above): set before execute(), by
    // whoever knows where the frame's layers can show and how far its
    // effects reach; it need not lie within the targets (it is cut to each).
    void setRenderArea(PixelRect area) noexcept { mRenderArea = area; }
    [[nodiscard]] std::optional<PixelRect> renderArea() const noexcept { return mRenderArea; }

    // Culls passes nobody consumes and computes resource lifetimes. Aborts
    // when called twice or when a pass reads a resource nobody writes first.
    void compile();
    // Runs the surviving passes in order through `backend`.
    void execute(FrameGraphBackend& backend);

    // The passes that ran, in order, with GPU times when `backend` timed
    // them (reads the timers; may wait for the GPU).
    [[nodiscard]] std::vector<ExecutedPass> executedPasses(FrameGraphBackend& backend) const;
    // Names of passes culled by compile().
    [[nodiscard]] std::vector<std::string> culledPasses() const;
    // The graph in Graphviz dot: passes, resources, culled ones dashed.
    [[nodiscard]] std::string graphviz() const;
    [[nodiscard]] std::size_t passCount() const noexcept { return mPasses.size(); }

private:
    struct Resource {
        std::string name;
        FrameTextureDesc desc;
        std::optional<std::uint32_t> imported;
        std::vector<std::size_t> writers;
        std::vector<std::size_t> readers;
        std::size_t firstUse = SIZE_MAX;
        std::size_t lastUse = 0;
        std::size_t references = 0;
        std::uint32_t texture = 0;
    };
    struct Pass {
        PassInfo info;
        Execute execute;
        std::vector<std::uint32_t> reads;
        std::vector<std::uint32_t> writes;
        bool sideEffect = false;
        std::size_t references = 0;
        bool culled = false;
    };

    std::vector<Resource> mResources;
    std::vector<Pass> mPasses;
    std::vector<std::size_t> mExecuted; // pass indices, in execution order
    std::optional<PixelRect> mRenderArea;
    bool mCompiled = false;
};

} // namespace marion
