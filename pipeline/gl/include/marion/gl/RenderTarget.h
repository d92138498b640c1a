#pragma once
// An offscreen framebuffer with texture attachments: the render targets every
// layer and effect draws into.

#include <marion/core/Export.h>
#include <marion/gl/GlObject.h>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace marion {

struct Extent {
    int width = 0;
    int height = 0;
    [[nodiscard]] constexpr bool operator==(const Extent&) const noexcept = default;
    [[nodiscard]] constexpr bool empty() const noexcept { return width <= 0 || height <= 0; }
};

// A rectangle of pixels in window coordinates (origin at the bottom left,
// as glViewport and glScissor take it): columns x .. x + width - 1, rows
// y .. y + height - 1.
struct PixelRect {
    int x = 0;
    int y = 0;
    int width = 0;
    int height = 0;
    [[nodiscard]] constexpr bool operator==(const PixelRect&) const noexcept = default;
    [[nodiscard]] constexpr bool empty() const noexcept { return width <= 0 || height <= 0; }
    // The whole of a target of `size`.
    [[nodiscard]] static constexpr PixelRect of(Extent size) noexcept {
        return {0, 0, size.width, size.height};
    }
};

// The smallest rectangle holding `a` and `b`; an empty one adds nothing.
[[nodiscard]] MARION_EXPORT PixelRect unite(PixelRect a, PixelRect b) noexcept;
// `rect` grown by `pixels` on every side and cut to a target of `size`; an
// empty rectangle stays empty.
[[nodiscard]] MARION_EXPORT PixelRect grow(PixelRect rect, int pixels, Extent size) noexcept;

enum class TextureFormat : std::uint8_t {
    RGBA8,
    SRGB8_ALPHA8,
    RGBA16F,
    RGBA32F,
    RG16F,
    RG32F,
    R32F,
    R16, // unsigned normalised: 16-bit codes (DepthCode of Reprojection.h)
    R32UI,
    RGBA32UI,
    Depth24,
    Depth32F,
};

// Whether `format` is a depth format.
[[nodiscard]] constexpr bool isDepthFormat(TextureFormat format) noexcept {
    return format == TextureFormat::Depth24 || format == TextureFormat::Depth32F;
}

struct RenderTargetDesc {
    std::vector<TextureFormat> colour;  // attachments 0..n-1
    std::optional<TextureFormat> depth; // depth attachment, if any
    float scale = 1.0f;                 // size relative to the output size
    [[nodiscard]] bool operator==(const RenderTargetDesc&) const = default;

    // The size of this target for an output of size `output` (at least 1x1).
    [[nodiscard]] MARION_EXPORT Extent sizeFor(Extent output) const noexcept;
};

class MARION_EXPORT RenderTarget {
public:
    // Allocates the attachments in the current context; `label` names them in
    // KHR_debug output. Throws GlError when the driver reports the framebuffer
    // incomplete or the size exceeds GL_MAX_RENDERBUFFER_SIZE / texture size.
    RenderTarget(const RenderTargetDesc& desc, Extent size, std::string_view label);

    // Binds the framebuffer for drawing, sets the viewport to its size and
    // enables every colour attachment as a draw buffer.
    void bindForDrawing() const;

    [[nodiscard]] const gl::Framebuffer& framebuffer() const noexcept { return mFramebuffer; }
    // Colour attachment `index`; aborts when out of range.
    [[nodiscard]] const gl::Texture& colour(std::size_t index) const noexcept;
    // The depth attachment; aborts when the target has none.
    [[nodiscard]] const gl::Texture& depth() const noexcept;
    [[nodiscard]] Extent size() const noexcept { return mSize; }
    [[nodiscard]] const RenderTargetDesc& desc() const noexcept { return mDesc; }

private:
    RenderTargetDesc mDesc;
    Extent mSize;
    gl::Framebuffer mFramebuffer{gl::NoCreate};
    std::vector<gl::Texture> mColour;
    gl::Texture mDepth{gl::NoCreate};
};

} // namespace marion
