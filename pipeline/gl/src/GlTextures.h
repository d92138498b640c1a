#pragma once
// 2D textures as render targets and frame-graph transients both make them:
// one place for the GL format of a TextureFormat, the sampling state, and the
// name of an incomplete framebuffer's status.

#include <marion/gl/GlObject.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/RenderTarget.h>

#include <string>

namespace marion::detail {

// The sized internal format of `format`.
[[nodiscard]] GLenum internalFormat(TextureFormat format) noexcept;

// An immutable single-level 2D texture of `format` and `size`, clamped at
// the edges; depth and integer formats sample nearest, the rest linearly.
// Labelled for debuggers when `label` is not empty.
[[nodiscard]] gl::Texture makeTexture2D(TextureFormat format, Extent size,
                                        const std::string& label = {});

// "GL_FRAMEBUFFER_INCOMPLETE_ATTACHMENT" and the like.
[[nodiscard]] const char* framebufferStatusName(GLenum status) noexcept;

} // namespace marion::detail
