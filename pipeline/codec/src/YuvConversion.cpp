#include "YuvConversion.h"

#include <algorithm>
#include <cstddef>

namespace marion::yuv {
namespace {

// BT.709, limited range (Y 16..235, Cb and Cr 16..240), times 2^16.
constexpr int YR = 11966, YG = 40254, YB = 4064;
constexpr int UR = -6591, UG = -22189, UB = 28780;
constexpr int VR = 28780, VG = -26142, VB = -2638;
constexpr int HALF = 1 << 15;

std::uint8_t clampByte(int v) {
    return static_cast<std::uint8_t>(std::clamp(v, 0, 255));
}

} // namespace

void fromRgb(const ImageView& image, const Planes& out, int codedWidth, int codedHeight) {
    const int bpp = bytesPerPixel(image.format);
    const int width = image.width;
    const int height = image.height;
    for (int y = 0; y < codedHeight; ++y) {
        const std::uint8_t* row = image.row(std::min(y, height - 1));
        std::uint8_t* luma = out.y + static_cast<std::ptrdiff_t>(y) * out.yStride;
        for (int x = 0; x < width; ++x) {
            const std::uint8_t* p = row + static_cast<std::ptrdiff_t>(x) * bpp;
            luma[x] = static_cast<std::uint8_t>(
                (YR * p[0] + YG * p[1] + YB * p[2] + HALF + (16 << 16)) >> 16);
        }
        for (int x = width; x < codedWidth; ++x) {
            luma[x] = luma[width - 1];
        }
    }
    for (int cy = 0; cy < codedHeight / 2; ++cy) {
        const std::uint8_t* top = image.row(std::min(2 * cy, height - 1));
        const std::uint8_t* bottom = image.row(std::min(2 * cy + 1, height - 1));
        std::uint8_t* u = out.u + static_cast<std::ptrdiff_t>(cy) * out.uStride;
        std::uint8_t* v = out.v + static_cast<std::ptrdiff_t>(cy) * out.vStride;
        for (int cx = 0; cx < codedWidth / 2; ++cx) {
            const std::ptrdiff_t left =
                static_cast<std::ptrdiff_t>(std::min(2 * cx, width - 1)) * bpp;
            const std::ptrdiff_t right =
                static_cast<std::ptrdiff_t>(std::min(2 * cx + 1, width - 1)) * bpp;
            // Sums of four, so the coefficients' scale grows by 4.
            const int r = top[left] + top[right] + bottom[left] + bottom[right];
            const int g = top[left + 1] + top[right + 1] + bottom[left + 1] + bottom[right + 1];
            const int b = top[left + 2] + top[right + 2] + bottom[left + 2] + bottom[right + 2];
            u[cx] = clampByte((UR * r + UG * g + UB * b + (HALF << 2) + (128 << 18)) >> 18);
            v[cx] = clampByte((VR * r + VG * g + VB * b + (HALF << 2) + (128 << 18)) >> 18);
        }
    }
}

void toRgba(const Planes& in, int width, int height, Matrix matrix, bool fullRange, Image& out) {
    // R = Y' + cr V, G = Y' - gu U - gv V, B = Y' + cb U, times 2^16, with
    // Y' = (Y - 16) x 255/219 and U, V scaled by 255/224 in limited range.
    const double kr = matrix == Matrix::Bt709 ? 0.2126 : 0.299;
    const double kb = matrix == Matrix::Bt709 ? 0.0722 : 0.114;
    const double kg = 1.0 - kr - kb;
    const double ys = fullRange ? 1.0 : 255.0 / 219.0;
    const double cs = fullRange ? 1.0 : 255.0 / 224.0;
    const auto fixed = [](double v) {
        return static_cast<int>(v * 65536.0 + (v < 0 ? -0.5 : 0.5));
    };
    const int yScale = fixed(ys);
    const int crR = fixed(2.0 * (1.0 - kr) * cs);
    const int cbB = fixed(2.0 * (1.0 - kb) * cs);
    const int cbG = fixed(2.0 * (1.0 - kb) * kb / kg * cs);
    const int crG = fixed(2.0 * (1.0 - kr) * kr / kg * cs);
    const int yOffset = fullRange ? 0 : 16;
    for (int y = 0; y < height; ++y) {
        const std::uint8_t* luma = in.y + static_cast<std::ptrdiff_t>(y) * in.yStride;
        const std::uint8_t* u = in.u + static_cast<std::ptrdiff_t>(y / 2) * in.uStride;
        const std::uint8_t* v = in.v + static_cast<std::ptrdiff_t>(y / 2) * in.vStride;
        std::uint8_t* row = out.row(y);
        for (int x = 0; x < width; ++x) {
            const int l = (luma[x] - yOffset) * yScale + HALF;
            const int cb = u[x / 2] - 128;
            const int cr = v[x / 2] - 128;
            std::uint8_t* p = row + static_cast<std::ptrdiff_t>(x) * 4;
            p[0] = clampByte((l + crR * cr) >> 16);
            p[1] = clampByte((l - cbG * cb - crG * cr) >> 16);
            p[2] = clampByte((l + cbB * cb) >> 16);
            p[3] = 255;
        }
    }
}

} // namespace marion::yuv
