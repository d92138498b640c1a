#include <marion/core/Assert.h>
#include <marion/core/Error.h>
#include <marion/core/Image.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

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

namespace {

// BT.601 luma of every pixel (grey images are their own luma).
std::vector<double> luma(const ImageView& image) {
    std::vector<double> out(static_cast<std::size_t>(image.width) *
                            static_cast<std::size_t>(image.height));
    const int bpp = bytesPerPixel(image.format);
    for (int y = 0; y < image.height; ++y) {
        const std::uint8_t* row = image.row(y);
        for (int x = 0; x < image.width; ++x) {
            const std::uint8_t* p = row + x * bpp;
            out[static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) +
                static_cast<std::size_t>(x)] =
                bpp >= 3 ? 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2] : static_cast<double>(p[0]);
        }
    }
    return out;
}

// Separable weighted blur with `kernel` (odd length), valid region only:
// the result is (width - k + 1) x (height - k + 1).
std::vector<double> blurValid(const std::vector<double>& in, int width, int height,
                              const std::vector<double>& kernel) {
    const int k = static_cast<int>(kernel.size());
    const int outW = width - k + 1;
    const int outH = height - k + 1;
    std::vector<double> horizontal(static_cast<std::size_t>(outW) *
                                   static_cast<std::size_t>(height));
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < outW; ++x) {
            double sum = 0.0;
            for (int i = 0; i < k; ++i) {
                sum += kernel[static_cast<std::size_t>(i)] *
                       in[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                          static_cast<std::size_t>(x + i)];
            }
            horizontal[static_cast<std::size_t>(y) * static_cast<std::size_t>(outW) +
                       static_cast<std::size_t>(x)] = sum;
        }
    }
    std::vector<double> out(static_cast<std::size_t>(outW) * static_cast<std::size_t>(outH));
    for (int y = 0; y < outH; ++y) {
        for (int x = 0; x < outW; ++x) {
            double sum = 0.0;
            for (int i = 0; i < k; ++i) {
                sum += kernel[static_cast<std::size_t>(i)] *
                       horizontal[static_cast<std::size_t>(y + i) * static_cast<std::size_t>(outW) +
                                  static_cast<std::size_t>(x)];
            }
            out[static_cast<std::size_t>(y) * static_cast<std::size_t>(outW) +
                static_cast<std::size_t>(x)] = sum;
        }
    }
    return out;
}

} // namespace

double structuralSimilarity(const ImageView& a, const ImageView& b) {
    MARION_ASSERT(a.width == b.width && a.height == b.height && a.format == b.format,
                  "structuralSimilarity(): images differ in size or format");
    const int width = a.width;
    const int height = a.height;
    // The 11-tap Gaussian of Wang et al.; a smaller image takes a box window
    // over all of itself.
    std::vector<double> kernel;
    const int side = std::min(width, height);
    if (side >= 11) {
        double total = 0.0;
        for (int i = -5; i <= 5; ++i) {
            kernel.push_back(std::exp(-(i * i) / (2.0 * 1.5 * 1.5)));
            total += kernel.back();
        }
        for (double& w : kernel) {
            w /= total;
        }
    } else {
        kernel.assign(static_cast<std::size_t>(side), 1.0 / side);
    }
    const std::vector<double> x = luma(a);
    const std::vector<double> y = luma(b);
    std::vector<double> xx(x.size());
    std::vector<double> yy(x.size());
    std::vector<double> xy(x.size());
    for (std::size_t i = 0; i < x.size(); ++i) {
        xx[i] = x[i] * x[i];
        yy[i] = y[i] * y[i];
        xy[i] = x[i] * y[i];
    }
    const std::vector<double> mx = blurValid(x, width, height, kernel);
    const std::vector<double> my = blurValid(y, width, height, kernel);
    const std::vector<double> mxx = blurValid(xx, width, height, kernel);
    const std::vector<double> myy = blurValid(yy, width, height, kernel);
    const std::vector<double> mxy = blurValid(xy, width, height, kernel);
    constexpr double C1 = (0.01 * 255.0) * (0.01 * 255.0);
    constexpr double C2 = (0.03 * 255.0) * (0.03 * 255.0);
    double sum = 0.0;
    for (std::size_t i = 0; i < mx.size(); ++i) {
        const double varX = mxx[i] - mx[i] * mx[i];
        const double varY = myy[i] - my[i] * my[i];
        const double cov = mxy[i] - mx[i] * my[i];
        sum += ((2.0 * mx[i] * my[i] + C1) * (2.0 * cov + C2)) /
               ((mx[i] * mx[i] + my[i] * my[i] + C1) * (varX + varY + C2));
    }
    return mx.empty() ? 1.0 : sum / static_cast<double>(mx.size());
}

ImageView Image::view() const noexcept {
    return ImageView{mPixels.data(), mWidth, mHeight, stride(), mFormat, RowOrder::TopDown};
}

} // namespace marion
