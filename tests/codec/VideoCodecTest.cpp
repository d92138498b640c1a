#include "TestSupport.h"

#include <marion/codec/ImageCodec.h>
#include <marion/codec/VideoCodec.h>
#include <marion/core/Error.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <random>

namespace marion {
namespace {

// The test picture with its disc `shift` pixels to the right: a frame of a
// camera that moved a little.
Image movingDisc(int width, int height, int shift = 0) {
    return test::shadedDisc(width, height, shift);
}

// The top-left width x height of `picture` (a decoded frame keeps the
// padding of odd sizes).
ImageView topLeft(const Image& picture, int width, int height) {
    ImageView view = picture.view();
    view.width = width;
    view.height = height;
    return view;
}

double psnr(const Image& source, const Image& decoded) {
    return peakSignalToNoise(source.view(), topLeft(decoded, source.width(), source.height()));
}

TEST(VideoCodecTest, LibX264IsAvailableHere) {
    const std::vector<std::string> encoders = H264Encoder::available();
    EXPECT_NE(std::find(encoders.begin(), encoders.end(), "libx264"), encoders.end());
}

TEST(VideoCodecTest, FirstFrameIsAnIdrAndTheNextArePredicted) {
    H264Encoder encoder({.encoder = "libx264"});
    H264Decoder decoder;
    AccessUnit unit;
    std::vector<std::size_t> sizes;
    for (int i = 0; i < 5; ++i) {
        const Image source = movingDisc(320, 180, i * 2);
        encoder.encode(source.view(), 85, false, unit);
        EXPECT_EQ(unit.keyframe, i == 0) << "frame " << i;
        // Annex B: every access unit starts with a start code.
        ASSERT_GE(unit.bytes.size(), 4U);
        EXPECT_EQ(unit.bytes[0], 0);
        EXPECT_EQ(unit.bytes[1], 0);
        const Image decoded = decoder.decode(unit.bytes);
        EXPECT_EQ(decoded.width(), 320);
        EXPECT_EQ(decoded.height(), 180);
        EXPECT_GT(psnr(source, decoded), 36.0) << "frame " << i;
        sizes.push_back(unit.bytes.size());
    }
    EXPECT_EQ(encoder.name(), "libx264");
    EXPECT_EQ(encoder.codecString().rfind("avc1.64", 0), 0U) << encoder.codecString();
    // A small motion costs a fraction of the keyframe.
    for (std::size_t i = 1; i < sizes.size(); ++i) {
        EXPECT_LT(sizes[i] * 3, sizes[0]) << "frame " << i;
    }
}

TEST(VideoCodecTest, KeyframesOnRequestAndOnEverySizeChange) {
    H264Encoder encoder({.encoder = "libx264"});
    H264Decoder decoder;
    AccessUnit unit;
    encoder.encode(movingDisc(256, 144).view(), 85, false, unit);
    EXPECT_TRUE(unit.keyframe);
    encoder.encode(movingDisc(256, 144, 1).view(), 85, true, unit);
    EXPECT_TRUE(unit.keyframe) << "asked for";
    encoder.encode(movingDisc(256, 144, 2).view(), 85, false, unit);
    EXPECT_FALSE(unit.keyframe);
    const Image larger = movingDisc(320, 240, 2);
    encoder.encode(larger.view(), 85, false, unit);
    EXPECT_TRUE(unit.keyframe) << "a new size restarts the stream";
    // A decoder that saw only the new stream decodes it: the IDR carries
    // its SPS and PPS.
    H264Decoder fresh;
    EXPECT_GT(psnr(larger, fresh.decode(unit.bytes)), 36.0);
}

TEST(VideoCodecTest, QualityChangesWithoutAKeyframeAndBuysPixels) {
    // Two streams from the same first frame; the second frame (the camera
    // moved) at a higher quality in one of them, still predicted.
    const Image first = movingDisc(320, 180);
    const Image second = movingDisc(320, 180, 3);
    double psnrAt[2] = {0.0, 0.0};
    std::size_t bytesAt[2] = {0, 0};
    for (const int index : {0, 1}) {
        H264Encoder encoder({.encoder = "libx264"});
        H264Decoder decoder;
        AccessUnit unit;
        encoder.encode(first.view(), 1, false, unit);
        (void)decoder.decode(unit.bytes);
        encoder.encode(second.view(), index == 0 ? 1 : 100, false, unit);
        EXPECT_FALSE(unit.keyframe);
        psnrAt[index] = psnr(second, decoder.decode(unit.bytes));
        bytesAt[index] = unit.bytes.size();
    }
    EXPECT_GT(psnrAt[1], psnrAt[0] + 1.0);
    EXPECT_GT(bytesAt[1], bytesAt[0]);
}

TEST(VideoCodecTest, BottomUpRowsAndRgbEncodeTheSamePicture) {
    const Image source = movingDisc(200, 120);
    // The same picture stored bottom-up, as GL reads it back.
    Image flipped(200, 120, PixelFormat::RGBA8);
    for (int y = 0; y < 120; ++y) {
        std::copy_n(source.view().row(119 - y), 200 * 4, flipped.row(y));
    }
    ImageView bottomUp = flipped.view();
    bottomUp.rowOrder = RowOrder::BottomUp;
    Image rgb(200, 120, PixelFormat::RGB8);
    for (int y = 0; y < 120; ++y) {
        for (int x = 0; x < 200; ++x) {
            std::copy_n(source.view().pixel(x, y), 3, rgb.pixel(x, y));
        }
    }
    for (const ImageView& view : {bottomUp, rgb.view()}) {
        H264Encoder encoder({.encoder = "libx264"});
        H264Decoder decoder;
        AccessUnit unit;
        encoder.encode(view, 85, false, unit);
        EXPECT_GT(psnr(source, decoder.decode(unit.bytes)), 36.0);
    }
}

TEST(VideoCodecTest, OddSizesArePaddedByTheirEdge) {
    const Image source = movingDisc(391, 221);
    H264Encoder encoder({.encoder = "libx264"});
    H264Decoder decoder;
    AccessUnit unit;
    encoder.encode(source.view(), 85, false, unit);
    const Image decoded = decoder.decode(unit.bytes);
    EXPECT_EQ(decoded.width(), 392);
    EXPECT_EQ(decoded.height(), 222);
    EXPECT_GT(psnr(source, decoded), 36.0);
    // The padding repeats the edge, not black or green.
    const std::uint8_t* edge = decoded.view().pixel(390, 100);
    const std::uint8_t* pad = decoded.view().pixel(391, 100);
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(edge[c], pad[c], 12) << "channel " << c;
    }
}

TEST(VideoCodecTest, HardPicturesStayFinite) {
    // Flat black, one 2x2 block, and noise that no predictor helps.
    H264Encoder encoder({.encoder = "libx264"});
    H264Decoder decoder;
    AccessUnit unit;
    Image black(64, 64, PixelFormat::RGBA8);
    encoder.encode(black.view(), 85, false, unit);
    EXPECT_GT(psnr(black, decoder.decode(unit.bytes)), 45.0);

    Image tiny(2, 2, PixelFormat::RGBA8);
    std::fill(tiny.bytes().begin(), tiny.bytes().end(), std::uint8_t{200});
    encoder.encode(tiny.view(), 85, false, unit);
    EXPECT_TRUE(unit.keyframe);
    EXPECT_GT(psnr(tiny, decoder.decode(unit.bytes)), 30.0);

    // Grey noise: 4:2:0 halves chroma, so coloured noise would measure the
    // subsampling, not the coding.
    Image noise(160, 90, PixelFormat::RGBA8);
    std::mt19937 random(7);
    for (int y = 0; y < 90; ++y) {
        for (int x = 0; x < 160; ++x) {
            std::uint8_t* p = noise.pixel(x, y);
            p[0] = p[1] = p[2] = static_cast<std::uint8_t>(random());
            p[3] = 255;
        }
    }
    encoder.encode(noise.view(), 85, false, unit);
    const double noisy = psnr(noise, decoder.decode(unit.bytes));
    EXPECT_TRUE(std::isfinite(noisy));
    EXPECT_GT(noisy, 15.0);
}

TEST(VideoCodecTest, FlatColoursComeBackWithinTheirRounding) {
    // The BT.709 conversion both ways, at the gamut's corners: no overflow,
    // no channel swapped, no offset.
    const std::vector<std::array<std::uint8_t, 3>> colours{
        {0, 0, 0}, {255, 255, 255}, {255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {200, 100, 50}};
    for (const auto& colour : colours) {
        Image flat(64, 48, PixelFormat::RGBA8);
        for (int y = 0; y < 48; ++y) {
            for (int x = 0; x < 64; ++x) {
                std::copy(colour.begin(), colour.end(), flat.pixel(x, y));
                flat.pixel(x, y)[3] = 255;
            }
        }
        H264Encoder encoder({.encoder = "libx264"});
        H264Decoder decoder;
        AccessUnit unit;
        encoder.encode(flat.view(), 95, false, unit);
        const Image decoded = decoder.decode(unit.bytes);
        const std::uint8_t* p = decoded.view().pixel(30, 20);
        for (std::size_t c = 0; c < 3; ++c) {
            EXPECT_NEAR(p[c], colour[c], 4) << "channel " << c << " of (" << int(colour[0]) << ", "
                                            << int(colour[1]) << ", " << int(colour[2]) << ")";
        }
    }
}

TEST(VideoCodecTest, BadInputSaysWhat) {
    EXPECT_THROW(H264Encoder({.encoder = "vp9"}), ImageError);
    EXPECT_THROW(H264Encoder({.encoder = "libx264", .threads = 0}), ImageError);
    H264Encoder encoder({.encoder = "libx264"});
    AccessUnit unit;
    EXPECT_THROW(encoder.encode(ImageView{}, 85, false, unit), ImageError);
    Image grey(16, 16, PixelFormat::Gray8);
    EXPECT_THROW(encoder.encode(grey.view(), 85, false, unit), ImageError);
    Image huge(1, 1, PixelFormat::RGBA8);
    ImageView tooWide = huge.view();
    tooWide.width = 9000;
    tooWide.stride = 9000 * 4;
    EXPECT_THROW(encoder.encode(tooWide, 85, false, unit), ImageError);
    // After errors the encoder still works, from an IDR.
    encoder.encode(movingDisc(64, 64).view(), 85, false, unit);
    EXPECT_TRUE(unit.keyframe);
}

TEST(VideoCodecTest, APredictedFrameWithoutItsReferenceDoesNotDecode) {
    H264Encoder encoder({.encoder = "libx264"});
    AccessUnit key;
    AccessUnit predicted;
    encoder.encode(movingDisc(128, 96).view(), 85, false, key);
    encoder.encode(movingDisc(128, 96, 3).view(), 85, false, predicted);
    ASSERT_FALSE(predicted.keyframe);
    H264Decoder decoder;
    EXPECT_THROW((void)decoder.decode(predicted.bytes), ImageError);
    // Garbage is refused the same way.
    const std::vector<std::uint8_t> junk(64, 0x5A);
    EXPECT_THROW((void)decoder.decode(junk), ImageError);
}

TEST(VideoCodecTest, RateFactorFallsAsQualityRises) {
    EXPECT_GT(h264RateFactor(30), h264RateFactor(85));
    EXPECT_GE(h264RateFactor(85), h264RateFactor(95));
    EXPECT_GE(h264RateFactor(-5), h264RateFactor(1));
    EXPECT_GE(h264RateFactor(1000), 8);
    EXPECT_LE(h264RateFactor(-5), 40);
}

} // namespace
} // namespace marion
