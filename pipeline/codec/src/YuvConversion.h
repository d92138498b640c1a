#pragma once
// RGB to YUV 4:2:0 and back for the H.264 codec (VideoCodec.cpp), written
// out rather than through libswscale: its SIMD paths read and write past the
// end of rows whose width is not a multiple of 16, which a mapped read-back
// buffer or a tightly packed image does not allow. Fixed-point, with
// coefficients from ITU-R BT.709 (and BT.601 for decoding other streams).

#include <marion/core/Image.h>

#include <cstdint>

namespace marion::yuv {

struct Planes {
    std::uint8_t* y = nullptr;
    std::uint8_t* u = nullptr;
    std::uint8_t* v = nullptr;
    int yStride = 0;
    int uStride = 0;
    int vStride = 0;
};

// `image` (RGBA8 or RGB8, either row order) into BT.709 limited-range
// 4:2:0 planes of codedWidth x codedHeight (even, at least the image's
// size): each chroma sample from the mean of its 2x2 pixels, the image's
// last column and row repeated into the padding.
void fromRgb(const ImageView& image, const Planes& out, int codedWidth, int codedHeight);

enum class Matrix : std::uint8_t { Bt709, Bt601 };

// 4:2:0 planes of width x height into `out` (RGBA8, top-down, that size).
void toRgba(const Planes& in, int width, int height, Matrix matrix, bool fullRange, Image& out);

} // namespace marion::yuv
