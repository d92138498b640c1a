#pragma once
// 8-bit images in CPU memory. A view states its row order and stride, so GL's
// bottom-up read-back reaches the encoders without a copy and without anyone
// assuming an orientation: row(0) is always the top of the picture.

#include <marion/core/Export.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace marion {

enum class PixelFormat : std::uint8_t { RGBA8, RGB8, Gray8 };
// How rows are stored: TopDown has the picture's top row first in memory;
// BottomUp (OpenGL's read-back order) has it last.
enum class RowOrder : std::uint8_t { TopDown, BottomUp };

// Bytes per pixel of `format`.
[[nodiscard]] constexpr int bytesPerPixel(PixelFormat format) noexcept {
    switch (format) {
    case PixelFormat::RGBA8:
        return 4;
    case PixelFormat::RGB8:
        return 3;
    case PixelFormat::Gray8:
        return 1;
    }
    return 0;
}

// A non-owning view of pixels someone else keeps alive.
struct ImageView {
    const std::uint8_t* data = nullptr; // first row in memory
    int width = 0;
    int height = 0;
    std::ptrdiff_t stride = 0; // bytes from one stored row to the next, >= width * bpp
    PixelFormat format = PixelFormat::RGBA8;
    RowOrder rowOrder = RowOrder::TopDown;

    // Row `y` of the picture, counted from its top.
    [[nodiscard]] const std::uint8_t* row(int y) const noexcept {
        const int stored = rowOrder == RowOrder::TopDown ? y : height - 1 - y;
        return data + std::ptrdiff_t{stored} * stride;
    }
    // Pixel (x, y) of the picture, y from the top.
    [[nodiscard]] const std::uint8_t* pixel(int x, int y) const noexcept {
        return row(y) + std::ptrdiff_t{x} * bytesPerPixel(format);
    }
    [[nodiscard]] bool empty() const noexcept {
        return data == nullptr || width <= 0 || height <= 0;
    }
};

// Peak signal-to-noise ratio of the colour channels of `b` against `a`, in
// dB (99 for identical images): the error measure of the quality studies.
// Aborts when sizes or formats differ.
[[nodiscard]] MARION_EXPORT double peakSignalToNoise(const ImageView& a,
                                                     const ImageView& b) noexcept;

// Mean structural similarity of `b` against `a` (Wang et al. 2004: luma,
// 11x11 Gaussian window with sigma 1.5, K1 = 0.01, K2 = 0.03), in [-1, 1],
// 1 for identical images; PSNR's perceptual companion in the quality
// studies. Images under 11 pixels a side use the whole image as the window.
// Aborts when sizes or formats differ.
[[nodiscard]] MARION_EXPORT double structuralSimilarity(const ImageView& a, const ImageView& b);

// An owned, tightly packed, top-down image.
class MARION_EXPORT Image {
public:
    Image() = default;
    // A zero-filled image; throws ImageError for non-positive or huge sizes.
    Image(int width, int height, PixelFormat format);
    // A top-down, tightly packed copy of `view` in the same format.
    [[nodiscard]] static Image copyOf(const ImageView& view);

    [[nodiscard]] ImageView view() const noexcept;
    [[nodiscard]] std::uint8_t* row(int y) noexcept { return mPixels.data() + y * stride(); }
    [[nodiscard]] std::uint8_t* pixel(int x, int y) noexcept {
        return row(y) + std::ptrdiff_t{x} * bytesPerPixel(mFormat);
    }
    [[nodiscard]] std::span<std::uint8_t> bytes() noexcept { return mPixels; }
    [[nodiscard]] std::span<const std::uint8_t> bytes() const noexcept { return mPixels; }
    [[nodiscard]] int width() const noexcept { return mWidth; }
    [[nodiscard]] int height() const noexcept { return mHeight; }
    [[nodiscard]] PixelFormat format() const noexcept { return mFormat; }
    [[nodiscard]] std::ptrdiff_t stride() const noexcept {
        return std::ptrdiff_t{mWidth} * bytesPerPixel(mFormat);
    }

private:
    std::vector<std::uint8_t> mPixels;
    int mWidth = 0;
    int mHeight = 0;
    PixelFormat mFormat = PixelFormat::RGBA8;
};

} // namespace marion
