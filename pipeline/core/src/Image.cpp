#include <marion/core/Error.h>
#include <marion/core/Image.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <string>

namespace marion {

namespace {
// 64 Mpixel: far above any output Marion serves, low enough that a corrupt
// header cannot make us allocate gigabytes.
constexpr std::int64_t MAX_PIXELS = std::int64_t{1} << 26;
} // namespace

Image::Image(int width, int height, PixelFormat format)
    : mWidth(width)
    , mHeight(height)
    , mFormat(format) {
    if (width <= 0 || height <= 0 || std::int64_t{width} * height > MAX_PIXELS) {
        throw ImageError("image size " + std::to_string(width) + "x" + std::to_string(height) +
                         " is empty or larger than " + std::to_string(MAX_PIXELS) + " pixels");
    }
    mPixels.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) *
                   static_cast<std::size_t>(bytesPerPixel(format)));
}

Image Image::copyOf(const ImageView& view) {
    Image image(view.width, view.height, view.format);
    const auto rowBytes = static_cast<std::size_t>(image.stride());
    for (int y = 0; y < view.height; ++y) {
        std::memcpy(image.row(y), view.row(y), rowBytes);
    }
    return image;
}

ImageView Image::view() const noexcept {
    return ImageView{mPixels.data(), mWidth, mHeight, stride(), mFormat, RowOrder::TopDown};
}

} // namespace marion
