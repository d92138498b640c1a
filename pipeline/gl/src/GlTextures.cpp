#include "GlTextures.h"

namespace marion::detail {

GLenum internalFormat(TextureFormat format) noexcept {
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
    case TextureFormat::RG32F:
        return GL_RG32F;
    case TextureFormat::R32F:
        return GL_R32F;
    case TextureFormat::R16:
        return GL_R16;
    case TextureFormat::R32UI:
        return GL_R32UI;
    case TextureFormat::RGBA32UI:
        return GL_RGBA32UI;
    case TextureFormat::Depth24:
        return GL_DEPTH_COMPONENT24;
    case TextureFormat::Depth32F:
        return GL_DEPTH_COMPONENT32F;
    }
    return GL_NONE;
}

gl::Texture makeTexture2D(TextureFormat format, Extent size, const std::string& label) {
    gl::Texture texture{GL_TEXTURE_2D};
    const GLuint id = texture.id();
    glTextureStorage2D(id, 1, internalFormat(format), size.width, size.height);
    const bool exact = isDepthFormat(format) || format == TextureFormat::R16 ||
                       format == TextureFormat::R32UI || format == TextureFormat::RGBA32UI;
    const GLint filter = exact ? GL_NEAREST : GL_LINEAR;
    glTextureParameteri(id, GL_TEXTURE_MIN_FILTER, filter);
    glTextureParameteri(id, GL_TEXTURE_MAG_FILTER, filter);
    glTextureParameteri(id, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTextureParameteri(id, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    if (!label.empty()) {
        glObjectLabel(GL_TEXTURE, id, static_cast<GLsizei>(label.size()), label.c_str());
    }
    return texture;
}

const char* framebufferStatusName(GLenum status) noexcept {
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

} // namespace marion::detail
