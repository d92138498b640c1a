// JpegEncoder with threads > 1: a frame cut into strips and joined with
// restart markers is, byte for byte, the file libjpeg's own encoder writes
// with that restart interval, and decodes to exactly the pixels of a
// one-piece encode.

#include <marion/codec/ImageCodec.h>
#include <marion/core/Error.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio> // jpeglib.h needs FILE
#include <cstdlib>
#include <jpeglib.h>
#include <random>
#include <string>

namespace marion {
namespace {

// A picture with detail in every block, so a strip's DC or AC data put in
// the wrong place would change the decoded pixels: a shaded disc over a
// gradient, with noise.
Image busyPicture(int width, int height, PixelFormat format = PixelFormat::RGBA8) {
    Image image(width, height, format);
    std::mt19937 random(static_cast<unsigned>(width * 7919 + height));
    std::uniform_int_distribution<int> noise(-12, 12);
    const int channels = bytesPerPixel(format);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            const double u = (x - width * 0.5) / std::max(1.0, std::min(width, height) * 0.4);
            const double v = (y - height * 0.5) / std::max(1.0, std::min(width, height) * 0.4);
            const bool inside = u * u + v * v < 1.0;
            std::uint8_t* p = image.pixel(x, y);
            for (int c = 0; c < channels; ++c) {
                const int base = inside
                                     ? 60 + 50 * c + static_cast<int>(80.0 * std::sin(x * 0.2 + c))
                                     : 20 + (y * 200) / height;
                p[c] = static_cast<std::uint8_t>(std::clamp(base + noise(random), 0, 255));
            }
            if (format == PixelFormat::RGBA8) {
                p[3] = 255;
            }
        }
    }
    return image;
}

// Restart markers in the entropy-coded data (after the scan header): every
// 0xFF there is followed by 0x00 (stuffing) or a marker.
int restartMarkers(const std::vector<std::uint8_t>& jpeg) {
    int count = 0;
    for (std::size_t i = 0; i + 1 < jpeg.size(); ++i) {
        if (jpeg[i] == 0xFF && jpeg[i + 1] >= 0xD0 && jpeg[i + 1] <= 0xD7) {
            ++count;
        }
    }
    return count;
}

bool hasRestartInterval(const std::vector<std::uint8_t>& jpeg) {
    for (std::size_t i = 0; i + 1 < jpeg.size(); ++i) {
        if (jpeg[i] == 0xFF && jpeg[i + 1] == 0xDD) {
            return true;
        }
        if (jpeg[i] == 0xFF && jpeg[i + 1] == 0xDA) {
            return false; // the interval comes before the scan
        }
    }
    return false;
}

// libjpeg (not TurboJPEG's API) encoding `image` top-down with TurboJPEG's
// settings as JpegEncoder uses them (quality, subsampling, accurate DCT,
// JFIF) and a restart every `restartMcus` MCUs.
std::vector<std::uint8_t> libjpegWithRestarts(const Image& image, const JpegSettings& settings,
                                              unsigned restartMcus) {
    jpeg_compress_struct compress{};
    jpeg_error_mgr errors{};
    compress.err = jpeg_std_error(&errors);
    jpeg_create_compress(&compress);
    unsigned char* buffer = nullptr;
    unsigned long size = 0;
    jpeg_mem_dest(&compress, &buffer, &size);
    compress.image_width = static_cast<JDIMENSION>(image.width());
    compress.image_height = static_cast<JDIMENSION>(image.height());
    compress.input_components = 4;
    compress.in_color_space = JCS_EXT_RGBX;
    jpeg_set_defaults(&compress);
    jpeg_set_quality(&compress, settings.quality, TRUE);
    compress.dct_method = settings.accurateDct ? JDCT_ISLOW : JDCT_IFAST;
    const int horizontal = settings.subsampling == ChromaSubsampling::S444 ? 1 : 2;
    const int vertical = settings.subsampling == ChromaSubsampling::S420 ? 2 : 1;
    compress.comp_info[0].h_samp_factor = horizontal;
    compress.comp_info[0].v_samp_factor = vertical;
    for (int c = 1; c < 3; ++c) {
        compress.comp_info[c].h_samp_factor = 1;
        compress.comp_info[c].v_samp_factor = 1;
    }
    compress.restart_interval = restartMcus;
    jpeg_start_compress(&compress, TRUE);
    while (compress.next_scanline < compress.image_height) {
        // libjpeg's row type is not const; it only reads the row.
        auto* row =
            const_cast<JSAMPLE*>(image.view().row(static_cast<int>(compress.next_scanline)));
        jpeg_write_scanlines(&compress, &row, 1);
    }
    jpeg_finish_compress(&compress);
    std::vector<std::uint8_t> out(buffer, buffer + size);
    std::free(buffer);
    jpeg_destroy_compress(&compress);
    return out;
}

// The restart interval a JPEG declares (DRI), or 0.
unsigned restartInterval(const std::vector<std::uint8_t>& jpeg) {
    for (std::size_t i = 0; i + 5 < jpeg.size(); ++i) {
        if (jpeg[i] == 0xFF && jpeg[i + 1] == 0xDD) {
            return (unsigned{jpeg[i + 4]} << 8U) | jpeg[i + 5];
        }
        if (jpeg[i] == 0xFF && jpeg[i + 1] == 0xDA) {
            return 0;
        }
    }
    return 0;
}

void expectSamePixels(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b,
                      const std::string& what) {
    const Image one = decodeJpeg(a);
    const Image other = decodeJpeg(b);
    ASSERT_EQ(one.width(), other.width()) << what;
    ASSERT_EQ(one.height(), other.height()) << what;
    EXPECT_TRUE(std::ranges::equal(one.bytes(), other.bytes())) << what;
}

TEST(JpegStripTest, StripsDecodeToTheOnePiecePixels) {
    JpegEncoder single;
    JpegEncoder striped(4);
    EXPECT_EQ(striped.threads(), 4);
    const std::pair<int, int> sizes[] = {{640, 360}, {1280, 720}, {333, 1000}, {1000, 333},
                                         {4096, 40}, {17, 4000},  {1, 4096},   {300, 300}};
    for (const auto& [width, height] : sizes) {
        const Image picture = busyPicture(width, height);
        for (const ChromaSubsampling subsampling :
             {ChromaSubsampling::S420, ChromaSubsampling::S422, ChromaSubsampling::S444}) {
            const JpegSettings settings{.quality = 80, .subsampling = subsampling};
            const std::string what = std::to_string(width) + "x" + std::to_string(height) +
                                     " subsampling " +
                                     std::to_string(static_cast<int>(subsampling));
            const auto reference = single.encode(picture.view(), settings);
            const auto joined = striped.encode(picture.view(), settings);
            expectSamePixels(reference, joined, what);
            // Cut where there is enough to share: a DRI and one marker per
            // boundary (at most 4 strips here, so 3).
            if (long{width} * height >= 4 * JpegEncoder::kMinStripPixels) {
                EXPECT_TRUE(hasRestartInterval(joined)) << what;
                EXPECT_EQ(restartMarkers(joined), 3) << what;
            }
            // The file libjpeg writes with the same restart interval (or
            // none, when the frame was not cut).
            EXPECT_EQ(joined, libjpegWithRestarts(picture, settings, restartInterval(joined)))
                << what;
        }
    }
}

TEST(JpegStripTest, BottomUpAndPaddedRowsAreCutAlike) {
    const Image picture = busyPicture(500, 420);
    const std::ptrdiff_t stride = 500 * 4 + 12;
    std::vector<std::uint8_t> flipped(static_cast<std::size_t>(stride) * 420, 0x5A);
    for (int y = 0; y < 420; ++y) {
        std::copy_n(picture.view().row(y), 500 * 4,
                    flipped.data() + static_cast<std::ptrdiff_t>(419 - y) * stride);
    }
    const ImageView bottomUp{flipped.data(),    500, 420, stride, PixelFormat::RGBA8,
                             RowOrder::BottomUp};
    JpegEncoder single;
    JpegEncoder striped(3);
    const auto reference = single.encode(picture.view());
    const auto joined = striped.encode(bottomUp);
    EXPECT_EQ(restartMarkers(joined), 2);
    expectSamePixels(reference, joined, "bottom-up, padded");
}

TEST(JpegStripTest, GreyFramesAreCutToo) {
    const Image picture = busyPicture(640, 480, PixelFormat::Gray8);
    JpegEncoder single;
    JpegEncoder striped(2);
    const auto joined = striped.encode(picture.view());
    EXPECT_EQ(restartMarkers(joined), 1);
    expectSamePixels(single.encode(picture.view()), joined, "grey");
}

TEST(JpegStripTest, RestartIntervalLimitCutsMoreStripsThanThreads) {
    // 4096 x 2048 at 4:4:4 is 512 x 256 MCUs; a restart interval counts at
    // most 65535 of them, so two threads need at least three strips.
    const Image picture = busyPicture(4096, 2048);
    const JpegSettings settings{.quality = 70, .subsampling = ChromaSubsampling::S444};
    JpegEncoder single;
    JpegEncoder striped(2);
    const auto joined = striped.encode(picture.view(), settings);
    EXPECT_EQ(restartMarkers(joined), 2); // 127 + 127 + 2 MCU rows
    expectSamePixels(single.encode(picture.view(), settings), joined, "4096x2048 4:4:4");
}

TEST(JpegStripTest, SmallFramesStayInOnePiece) {
    JpegEncoder single;
    JpegEncoder striped(4);
    for (const auto& [width, height] : {std::pair{1, 1}, std::pair{16, 16}, std::pair{160, 90},
                                        std::pair{7, 3}, std::pair{256, 256}}) {
        const Image picture = busyPicture(width, height);
        const auto joined = striped.encode(picture.view());
        EXPECT_FALSE(hasRestartInterval(joined)) << width << "x" << height;
        // Byte for byte the one-piece file: nothing was cut.
        EXPECT_EQ(joined, single.encode(picture.view())) << width << "x" << height;
    }
}

TEST(JpegStripTest, OneEncoderServesFramesOfEverySizeInTurn) {
    JpegEncoder single;
    JpegEncoder striped(2);
    for (int round = 0; round < 3; ++round) {
        for (const auto& [width, height] :
             {std::pair{1280, 720}, std::pair{64, 64}, std::pair{640, 360}, std::pair{720, 1280}}) {
            const Image picture = busyPicture(width, height);
            expectSamePixels(single.encode(picture.view()), striped.encode(picture.view()),
                             std::to_string(width) + "x" + std::to_string(height));
        }
    }
}

TEST(JpegStripTest, BadThreadCountsAndMovedFromEncodersAreErrors) {
    EXPECT_THROW(JpegEncoder(0), ImageError);
    EXPECT_THROW(JpegEncoder(-3), ImageError);
    EXPECT_THROW(JpegEncoder(65), ImageError);
    JpegEncoder striped(2);
    JpegEncoder moved = std::move(striped);
    const Image picture = busyPicture(640, 360);
    EXPECT_THROW((void)striped.encode(picture.view()),
                 ImageError); // NOLINT(bugprone-use-after-move)
    EXPECT_EQ(restartMarkers(moved.encode(picture.view())), 1);
    // Quality is checked before any strip is cut.
    EXPECT_THROW((void)moved.encode(picture.view(), {.quality = 0}), ImageError);
}

} // namespace
} // namespace marion
