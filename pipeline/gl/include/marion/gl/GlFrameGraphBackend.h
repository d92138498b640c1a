#pragma once
// The OpenGL side of the frame graph, one per context: a pool of transient
// textures kept across frames (a texture of the same size and format is
// reused, by passes of one frame whose lifetimes do not overlap and by the
// next frame), framebuffers cached per attachment set, the frame's render
// area as the scissor, and a GL_TIME_ELAPSED query around every executed pass.

#include <marion/core/Export.h>
#include <marion/gl/FrameGraph.h>
#include <marion/gl/GlObject.h>

#include <cstdint>
#include <map>
#include <vector>

namespace marion {

class MARION_EXPORT GlFrameGraphBackend final : public FrameGraphBackend {
public:
    // Needs the owning context current; `timing` adds the timer queries.
    explicit GlFrameGraphBackend(bool timing = true);
    ~GlFrameGraphBackend() override;

    std::uint32_t acquire(const FrameTextureDesc& desc) override;
    void release(std::uint32_t texture, const FrameTextureDesc& desc) override;
    // The scissor test is on while a pass's targets are bound with an area
    // smaller than them, and off again after every pass.
    void bindTargets(std::span<const std::uint32_t> colour, std::uint32_t depth, Extent size,
                     PixelRect area) override;
    void beginPass(std::size_t ordinal) override;
    void endPass(std::size_t ordinal) override;
    [[nodiscard]] double passMilliseconds(std::size_t ordinal) override;

    // Ends a frame: pooled textures unused for the last `keepFrames` frames
    // are deleted (so a resolution change does not keep the old size forever).
    void endFrame(int keepFrames = 2);

    struct Stats {
        std::size_t texturesMade = 0;   // over the backend's life
        std::size_t texturesPooled = 0; // now, free and in use
        std::size_t framebuffers = 0;   // cached now
    };
    [[nodiscard]] Stats stats() const noexcept;

private:
    struct PooledTexture {
        gl::Texture texture{gl::NoCreate};
        FrameTextureDesc desc;
        bool inUse = false;
        std::uint64_t lastFrame = 0;
    };
    std::vector<PooledTexture> mPool;
    std::map<std::vector<std::uint32_t>, gl::Framebuffer> mFramebuffers; // key: colour..., depth
    std::vector<gl::Query> mQueries;
    bool mTiming;
    std::uint64_t mFrame = 1;
    std::size_t mMade = 0;
};

} // namespace marion
