#include <marion/core/Assert.h>
#include <marion/core/Error.h>
#include <marion/core/Image.h>

#include <algorithm>
#include <cmath>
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

double peakSignalToNoise(const ImageView& a, const ImageView& b) noexcept {
    MARION_ASSERT(a.width == b.width && a.height == b.height && a.format == b.format,
                  "peakSignalToNoise(): images differ in size or format");
    const int channels = std::min(bytesPerPixel(a.format), 3);
    double squared = 0.0;
    for (int y = 0; y < a.height; ++y) {
        const std::uint8_t* rowA = a.row(y);
        const std::uint8_t* rowB = b.row(y);
        for (int x = 0; x < a.width; ++x) {
            for (int c = 0; c < channels; ++c) {
                const int offset = x * bytesPerPixel(a.format) + c;
                const double d = static_cast<double>(int{rowA[offset]} - int{rowB[offset]});
                squared += d * d;
            }
        }
    }
    const double mse = squared / (static_cast<double>(channels) * a.width * a.height);
    return mse == 0.0 ? 99.0 : 10.0 * std::log10(255.0 * 255.0 / mse);
}

ImageView Image::view() const noexcept {
    return ImageView{mPixels.data(), mWidth, mHeight, stride(), mFormat, RowOrder::TopDown};
}

} // namespace marion
