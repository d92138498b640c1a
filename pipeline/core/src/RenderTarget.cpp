#include <marion/core/Assert.h>
#include <marion/core/Error.h>
#include <marion/core/OpenGL.h>
#include <marion/core/RenderTarget.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace marion {
namespace {

GLenum internalFormat(TextureFormat format) {
    switch (format) {
    case TextureFormat::RGBA8:
        return GL_RGBA8;
    case TextureFormat::SRGB8_ALPHA8:
        return GL_SRGB8_ALPHA8;
    case TextureFormat::RGBA16F:
        return GL_RGBA16F;
    case TextureFormat::RGBA32F:
        return GL_RGBA32F;
    case TextureFormat::RG16F:
        return GL_RG16F;
    case TextureFormat::R32F:
        return GL_R32F;
    case TextureFormat::R32UI:
        return GL_R32UI;
    case TextureFormat::Depth24:
        return GL_DEPTH_COMPONENT24;
    case TextureFormat::Depth32F:
        return GL_DEPTH_COMPONENT32F;
    }
    return GL_NONE;
}

const char* statusName(GLenum status) {
    switch (status) {
    case GL_FRAMEBUFFER_UNDEFINED:
        return "GL_FRAMEBUFFER_UNDEFINED";
    case GL_FRAMEBUFFER_INCOMPLETE_ATTACHMENT:
        return "GL_FRAMEBUFFER_INCOMPLETE_ATTACHMENT";
    case GL_FRAMEBUFFER_INCOMPLETE_MISSING_ATTACHMENT:
        return "GL_FRAMEBUFFER_INCOMPLETE_MISSING_ATTACHMENT";
    case GL_FRAMEBUFFER_UNSUPPORTED:
        return "GL_FRAMEBUFFER_UNSUPPORTED";
    case GL_FRAMEBUFFER_INCOMPLETE_MULTISAMPLE:
        return "GL_FRAMEBUFFER_INCOMPLETE_MULTISAMPLE";
    default:
        return "an unknown status";
    }
}

gl::Texture makeAttachment(TextureFormat format, Extent size, const std::string& label) {
    gl::Texture texture{GL_TEXTURE_2D};
    glTextureStorage2D(texture.id(), 1, internalFormat(format), size.width, size.height);
    const bool integer = format == TextureFormat::R32UI;
    const GLint filter = (isDepthFormat(format) || integer) ? GL_NEAREST : GL_LINEAR;
    glTextureParameteri(texture.id(), GL_TEXTURE_MIN_FILTER, filter);
    glTextureParameteri(texture.id(), GL_TEXTURE_MAG_FILTER, filter);
    glTextureParameteri(texture.id(), GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTextureParameteri(texture.id(), GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glObjectLabel(GL_TEXTURE, texture.id(), static_cast<GLsizei>(label.size()), label.c_str());
    return texture;
}

} // namespace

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
            makeAttachment(desc.colour[i], size, name + ".colour" + std::to_string(i)));
        glNamedFramebufferTexture(mFramebuffer.id(), GL_COLOR_ATTACHMENT0 + static_cast<GLenum>(i),
                                  mColour.back().id(), 0);
    }
    if (desc.depth) {
        mDepth = makeAttachment(*desc.depth, size, name + ".depth");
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
                      statusName(status));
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
