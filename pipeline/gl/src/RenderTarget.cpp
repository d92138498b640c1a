#include "GlTextures.h"

#include <marion/core/Assert.h>
#include <marion/core/Error.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/RenderTarget.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace marion {

PixelRect unite(PixelRect a, PixelRect b) noexcept {
    if (a.empty()) {
        return b.empty() ? PixelRect{} : b;
    }
    if (b.empty()) {
        return a;
    }
    const int x0 = std::min(a.x, b.x);
    const int y0 = std::min(a.y, b.y);
    const int x1 = std::max(a.x + a.width, b.x + b.width);
    const int y1 = std::max(a.y + a.height, b.y + b.height);
    return {x0, y0, x1 - x0, y1 - y0};
}

PixelRect grow(PixelRect rect, int pixels, Extent size) noexcept {
    if (rect.empty()) {
        return {};
    }
    // In 64 bits: a rectangle near INT_MAX grown by a large margin cannot wrap.
    const auto cut = [](std::int64_t v, int length) {
        return static_cast<int>(std::clamp<std::int64_t>(v, 0, std::max(length, 0)));
    };
    const std::int64_t margin = std::max(pixels, 0);
    const int x0 = cut(std::int64_t{rect.x} - margin, size.width);
    const int y0 = cut(std::int64_t{rect.y} - margin, size.height);
    const int x1 = cut(std::int64_t{rect.x} + rect.width + margin, size.width);
    const int y1 = cut(std::int64_t{rect.y} + rect.height + margin, size.height);
    if (x1 <= x0 || y1 <= y0) {
        return {};
    }
    return {x0, y0, x1 - x0, y1 - y0};
}

Extent RenderTargetDesc::sizeFor(Extent output) const noexcept {
    const auto scaled = [this](int length) {
        return std::max(1, static_cast<int>(std::lround(static_cast<double>(length) *
                                                        static_cast<double>(scale))));
    };
    return {scaled(output.width), scaled(output.height)};
}

RenderTarget::RenderTarget(const RenderTargetDesc& desc, Extent size, std::string_view label)
    : mDesc(desc)
    , mSize(size) {
    MARION_ASSERT(!size.empty(), "RenderTarget::RenderTarget(): empty size");
    MARION_ASSERT(!desc.depth || isDepthFormat(*desc.depth),
                  "RenderTarget::RenderTarget(): depth attachment with a colour format");
    GLint maxTexture = 0;
    GLint maxWidth = 0;
    GLint maxHeight = 0;
    GLint maxDrawBuffers = 0;
    glGetIntegerv(GL_MAX_TEXTURE_SIZE, &maxTexture);
    glGetIntegerv(GL_MAX_FRAMEBUFFER_WIDTH, &maxWidth);
    glGetIntegerv(GL_MAX_FRAMEBUFFER_HEIGHT, &maxHeight);
    glGetIntegerv(GL_MAX_DRAW_BUFFERS, &maxDrawBuffers);
    const std::string name(label);
    if (size.width > std::min(maxTexture, maxWidth) ||
        size.height > std::min(maxTexture, maxHeight)) {
        throw GlError("render target " + name + " of " + std::to_string(size.width) + "x" +
                      std::to_string(size.height) + " exceeds this device's limit of " +
                      std::to_string(std::min(maxTexture, maxWidth)) + "x" +
                      std::to_string(std::min(maxTexture, maxHeight)));
    }
    MARION_ASSERT(desc.colour.size() <= static_cast<std::size_t>(maxDrawBuffers),
                  "RenderTarget::RenderTarget(): more colour attachments than GL_MAX_DRAW_BUFFERS");

    mFramebuffer = gl::Framebuffer{};
    glObjectLabel(GL_FRAMEBUFFER, mFramebuffer.id(), static_cast<GLsizei>(name.size()),
                  name.c_str());
    for (std::size_t i = 0; i < desc.colour.size(); ++i) {
        MARION_ASSERT(!isDepthFormat(desc.colour[i]),
                      "RenderTarget::RenderTarget(): colour attachment with a depth format");
        mColour.push_back(
            detail::makeTexture2D(desc.colour[i], size, name + ".colour" + std::to_string(i)));
        glNamedFramebufferTexture(mFramebuffer.id(), GL_COLOR_ATTACHMENT0 + static_cast<GLenum>(i),
                                  mColour.back().id(), 0);
    }
    if (desc.depth) {
        mDepth = detail::makeTexture2D(*desc.depth, size, name + ".depth");
        glNamedFramebufferTexture(mFramebuffer.id(), GL_DEPTH_ATTACHMENT, mDepth.id(), 0);
    }
    std::vector<GLenum> drawBuffers;
    for (std::size_t i = 0; i < desc.colour.size(); ++i) {
        drawBuffers.push_back(GL_COLOR_ATTACHMENT0 + static_cast<GLenum>(i));
    }
    if (drawBuffers.empty()) {
        glNamedFramebufferDrawBuffer(mFramebuffer.id(), GL_NONE);
        glNamedFramebufferReadBuffer(mFramebuffer.id(), GL_NONE);
    } else {
        glNamedFramebufferDrawBuffers(mFramebuffer.id(), static_cast<GLsizei>(drawBuffers.size()),
                                      drawBuffers.data());
    }
    const GLenum status = glCheckNamedFramebufferStatus(mFramebuffer.id(), GL_DRAW_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE) {
        throw GlError("render target " + name + " is incomplete: the driver reports " +
                      detail::framebufferStatusName(status));
    }
}

void RenderTarget::bindForDrawing() const {
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, mFramebuffer.id());
    glViewport(0, 0, mSize.width, mSize.height);
}

const gl::Texture& RenderTarget::colour(std::size_t index) const noexcept {
    MARION_ASSERT(index < mColour.size(), "RenderTarget::colour(): no such colour attachment");
    return mColour[index];
}

const gl::Texture& RenderTarget::depth() const noexcept {
    MARION_ASSERT(static_cast<bool>(mDepth), "RenderTarget::depth(): the target has no depth");
    return mDepth;
}

} // namespace marion
