#include "GlTextures.h"

#include <marion/core/Assert.h>
#include <marion/core/Error.h>
#include <marion/gl/GlFrameGraphBackend.h>
#include <marion/gl/OpenGL.h>

#include <algorithm>
#include <string>

namespace marion {

GlFrameGraphBackend::GlFrameGraphBackend(bool timing)
    : mTiming(timing) {}

GlFrameGraphBackend::~GlFrameGraphBackend() = default;

std::uint32_t GlFrameGraphBackend::acquire(const FrameTextureDesc& desc) {
    for (PooledTexture& pooled : mPool) {
        if (!pooled.inUse && pooled.desc == desc) {
            pooled.inUse = true;
            pooled.lastFrame = mFrame;
            return pooled.texture.id();
        }
    }
    GLint maxSize = 0;
    glGetIntegerv(GL_MAX_TEXTURE_SIZE, &maxSize);
    if (desc.size.width > maxSize || desc.size.height > maxSize) {
        throw GlError("frame texture of " + std::to_string(desc.size.width) + "x" +
                      std::to_string(desc.size.height) + " exceeds this device's limit of " +
                      std::to_string(maxSize));
    }
    PooledTexture made;
    made.texture = detail::makeTexture2D(desc.format, desc.size);
    made.desc = desc;
    const GLuint id = made.texture.id();
    made.inUse = true;
    made.lastFrame = mFrame;
    ++mMade;
    mPool.push_back(std::move(made));
    return id;
}

void GlFrameGraphBackend::release(std::uint32_t texture, const FrameTextureDesc& desc) {
    for (PooledTexture& pooled : mPool) {
        if (pooled.texture.id() == texture) {
            MARION_ASSERT(
                pooled.inUse && pooled.desc == desc,
                "GlFrameGraphBackend::release(): texture not acquired with this description");
            pooled.inUse = false;
            return;
        }
    }
    MARION_ASSERT(false, "GlFrameGraphBackend::release(): not a pooled texture");
}

void GlFrameGraphBackend::bindTargets(std::span<const std::uint32_t> colour, std::uint32_t depth,
                                      Extent size, PixelRect area) {
    std::vector<std::uint32_t> key(colour.begin(), colour.end());
    key.push_back(depth);
    auto it = mFramebuffers.find(key);
    if (it == mFramebuffers.end()) {
        gl::Framebuffer framebuffer;
        std::vector<GLenum> drawBuffers;
        for (std::size_t i = 0; i < colour.size(); ++i) {
            glNamedFramebufferTexture(framebuffer.id(),
                                      GL_COLOR_ATTACHMENT0 + static_cast<GLenum>(i), colour[i], 0);
            drawBuffers.push_back(GL_COLOR_ATTACHMENT0 + static_cast<GLenum>(i));
        }
        if (depth != 0) {
            glNamedFramebufferTexture(framebuffer.id(), GL_DEPTH_ATTACHMENT, depth, 0);
        }
        if (drawBuffers.empty()) {
            glNamedFramebufferDrawBuffer(framebuffer.id(), GL_NONE);
        } else {
            glNamedFramebufferDrawBuffers(
                framebuffer.id(), static_cast<GLsizei>(drawBuffers.size()), drawBuffers.data());
        }
        const GLenum status = glCheckNamedFramebufferStatus(framebuffer.id(), GL_DRAW_FRAMEBUFFER);
        if (status != GL_FRAMEBUFFER_COMPLETE) {
            throw GlError(std::string("a frame-graph pass's targets form an incomplete "
                                      "framebuffer: ") +
                          detail::framebufferStatusName(status));
        }
        it = mFramebuffers.emplace(std::move(key), std::move(framebuffer)).first;
    }
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, it->second.id());
    glViewport(0, 0, size.width, size.height);
    if (area == PixelRect::of(size)) {
        glDisable(GL_SCISSOR_TEST);
    } else {
        glEnable(GL_SCISSOR_TEST);
        glScissor(area.x, area.y, area.width, area.height);
    }
}

void GlFrameGraphBackend::beginPass(std::size_t ordinal) {
    if (!mTiming) {
        return;
    }
    while (mQueries.size() <= ordinal) {
        mQueries.emplace_back(GL_TIME_ELAPSED);
    }
    glBeginQuery(GL_TIME_ELAPSED, mQueries[ordinal].id());
}

void GlFrameGraphBackend::endPass(std::size_t) {
    // A pass's render area ends with it: what runs next (a read-back, a
    // blit, a pass without targets of its own) sees the whole target.
    glDisable(GL_SCISSOR_TEST);
    if (mTiming) {
        glEndQuery(GL_TIME_ELAPSED);
    }
}

double GlFrameGraphBackend::passMilliseconds(std::size_t ordinal) {
    if (!mTiming || ordinal >= mQueries.size()) {
        return -1.0;
    }
    GLuint64 nanoseconds = 0;
    glGetQueryObjectui64v(mQueries[ordinal].id(), GL_QUERY_RESULT, &nanoseconds);
    const double milliseconds = static_cast<double>(nanoseconds) * 1e-6;
    // No pass takes a minute: a larger value is a driver's broken timer
    // (llvmpipe reports the first query of a context as the time since boot).
    return milliseconds < 60'000.0 ? milliseconds : -1.0;
}

void GlFrameGraphBackend::endFrame(int keepFrames) {
    const auto stale = [this, keepFrames](const PooledTexture& pooled) {
        return !pooled.inUse && pooled.lastFrame + static_cast<std::uint64_t>(keepFrames) < mFrame;
    };
    if (std::any_of(mPool.begin(), mPool.end(), stale)) {
        // Framebuffers may name the textures about to go.
        mFramebuffers.clear();
        std::erase_if(mPool, stale);
    }
    ++mFrame;
}

GlFrameGraphBackend::Stats GlFrameGraphBackend::stats() const noexcept {
    return {mMade, mPool.size(), mFramebuffers.size()};
}

} // namespace marion
