#include "TestSupport.h"

#include <marion/codec/ImageCodec.h>
#include <marion/core/Error.h>
#include <marion/core/FileIo.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace marion {
namespace {

Image testPicture(int width, int height) {
    return test::shadedDisc(width, height);
}

TEST(ImageCodecTest, JpegRoundTripStaysWithinTolerance) {
    // Stated tolerance: at quality 90 with 4:2:0 chroma, a smooth rendering
    // decodes at PSNR >= 40 dB; at quality 60, >= 34 dB.
    const Image picture = testPicture(320, 180);
    JpegEncoder encoder;
    for (const auto& [quality, minimum] : {std::pair{90, 40.0}, std::pair{60, 34.0}}) {
        const auto jpeg = encoder.encode(picture.view(), {.quality = quality});
        const Image decoded = decodeJpeg(jpeg);
        ASSERT_EQ(decoded.width(), 320);
        ASSERT_EQ(decoded.height(), 180);
        EXPECT_GE(peakSignalToNoise(picture.view(), decoded.view()), minimum)
            << "quality " << quality;
    }
}

TEST(ImageCodecTest, HigherQualityCostsBytesAndGainsAccuracy) {
    const Image picture = testPicture(320, 180);
    JpegEncoder encoder;
    const auto low = encoder.encode(picture.view(), {.quality = 40});
    const auto high = encoder.encode(picture.view(), {.quality = 95});
    EXPECT_LT(low.size(), high.size());
    EXPECT_LT(peakSignalToNoise(picture.view(), decodeJpeg(low).view()),
              peakSignalToNoise(picture.view(), decodeJpeg(high).view()));
}

TEST(ImageCodecTest, BottomUpViewEncodesTheSamePicture) {
    const Image picture = testPicture(64, 48);
    Image flipped(64, 48, PixelFormat::RGBA8);
    for (int y = 0; y < 48; ++y) {
        std::copy_n(picture.view().row(y), 64 * 4, flipped.row(47 - y));
    }
    ImageView bottomUp = flipped.view();
    bottomUp.rowOrder = RowOrder::BottomUp;
    JpegEncoder encoder;
    EXPECT_EQ(encoder.encode(picture.view()), encoder.encode(bottomUp));
    EXPECT_EQ(encodePng(picture.view()), encodePng(bottomUp));
}

TEST(ImageCodecTest, PaddedStrideIsHonoured) {
    const Image picture = testPicture(30, 20);
    const std::ptrdiff_t stride = 30 * 4 + 8;
    std::vector<std::uint8_t> padded(static_cast<std::size_t>(stride) * 20, 0xEE);
    for (int y = 0; y < 20; ++y) {
        std::copy_n(picture.view().row(y), 30 * 4, padded.data() + y * stride);
    }
    const ImageView view{padded.data(), 30, 20, stride, PixelFormat::RGBA8, RowOrder::TopDown};
    const Image decoded = decodePng(encodePng(view));
    EXPECT_TRUE(std::ranges::equal(decoded.bytes(), picture.bytes()));
}

TEST(ImageCodecTest, PngIsLossless) {
    const Image picture = testPicture(33, 17);
    const Image decoded = decodePng(encodePng(picture.view()));
    ASSERT_EQ(decoded.width(), 33);
    EXPECT_TRUE(std::ranges::equal(decoded.bytes(), picture.bytes()));
}

TEST(ImageCodecTest, BadInputsGiveImageErrors) {
    JpegEncoder encoder;
    const Image picture = testPicture(8, 8);
    EXPECT_THROW((void)encoder.encode(picture.view(), {.quality = 0}), ImageError);
    EXPECT_THROW((void)encoder.encode(picture.view(), {.quality = 101}), ImageError);
    EXPECT_THROW((void)encoder.encode(ImageView{}), ImageError);
    ImageView shortStride = picture.view();
    shortStride.stride = 4;
    EXPECT_THROW((void)encoder.encode(shortStride), ImageError);

    const std::vector<std::uint8_t> garbage(100, 0x42);
    EXPECT_THROW((void)decodeJpeg(garbage), ImageError);
    EXPECT_THROW((void)decodePng(garbage), ImageError);
    EXPECT_THROW((void)decodeJpeg({}), ImageError);
    EXPECT_THROW(Image(0, 10, PixelFormat::RGBA8), ImageError);
    EXPECT_THROW(Image(100000, 100000, PixelFormat::RGBA8), ImageError);
}

TEST(ImageCodecTest, TruncatedJpegNeverCrashes) {
    JpegEncoder encoder;
    const auto jpeg = encoder.encode(testPicture(64, 64).view());
    for (const std::size_t keep :
         {std::size_t{2}, std::size_t{20}, jpeg.size() / 2, jpeg.size() - 2}) {
        const std::vector<std::uint8_t> cut(jpeg.begin(), jpeg.begin() + static_cast<long>(keep));
        try {
            const Image image = decodeJpeg(cut);
            EXPECT_EQ(image.width(), 64); // libjpeg may fill a truncated tail with grey
        } catch (const ImageError&) {
        }
    }
}

TEST(ImageCodecTest, FilesByExtension) {
    test::ScratchDir scratch;
    const Image picture = testPicture(20, 10);
    writeImageFile(scratch.path() / "a.PNG", picture.view());
    writeImageFile(scratch.path() / "a.jpeg", picture.view());
    EXPECT_EQ(readImageFile(scratch.path() / "a.PNG").width(), 20);
    EXPECT_EQ(readImageFile(scratch.path() / "a.jpeg").height(), 10);
    EXPECT_THROW(writeImageFile(scratch.path() / "a.bmp", picture.view()), ImageError);
    EXPECT_THROW((void)readImageFile(scratch.path() / "missing.png"), IoError);
    EXPECT_THROW(writeImageFile(scratch.path() / "no/such/dir/a.png", picture.view()), IoError);
    // A file with the wrong content for its extension names the file.
    writeFileAtomically(scratch.path() / "fake.png", std::vector<std::uint8_t>(10, 1));
    try {
        (void)readImageFile(scratch.path() / "fake.png");
        ADD_FAILURE() << "read a fake PNG";
    } catch (const ImageError& error) {
        EXPECT_NE(std::string(error.what()).find("fake.png"), std::string::npos);
    }
    for (const auto& entry : std::filesystem::directory_iterator(scratch.path())) {
        EXPECT_EQ(entry.path().string().find(".partial"), std::string::npos)
            << "no temporary file is left behind: " << entry.path();
    }
}

} // namespace
} // namespace marion
