// The golden-image helper itself: missing baselines, tolerances, failure output.
#include "GoldenImage.h"
#include "TestSupport.h"

#include <marion/codec/ImageCodec.h>
#include <marion/core/Image.h>

#include <gtest/gtest.h>

#include <string>

namespace marion::test {
namespace {

Image gradient(int width, int height) {
    Image image(width, height, PixelFormat::RGBA8);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            std::uint8_t* p = image.pixel(x, y);
            p[0] = static_cast<std::uint8_t>(x * 255 / (width - 1));
            p[1] = static_cast<std::uint8_t>(y * 255 / (height - 1));
            p[2] = 128;
            p[3] = 255;
        }
    }
    return image;
}

class GoldenImageTest : public ::testing::Test {
protected:
    ScratchDir scratch;
    GoldenPaths paths{scratch.path() / "baselines", scratch.path() / "output"};
};

TEST_F(GoldenImageTest, MissingBaselineIsWrittenAndFails) {
    const Image image = gradient(40, 30);
    const GoldenResult first = compareWithGolden(image.view(), "g", {}, paths);
    EXPECT_EQ(first.status, GoldenResult::Status::MissingBaseline);
    ASSERT_TRUE(std::filesystem::exists(paths.baselines / "g.png"));
    const GoldenResult second = compareWithGolden(image.view(), "g", {}, paths);
    EXPECT_EQ(second.status, GoldenResult::Status::Match);
    EXPECT_EQ(second.maxDelta, 0);
}

TEST_F(GoldenImageTest, DeltasWithinToleranceMatch) {
    Image image = gradient(100, 100);
    ASSERT_EQ(compareWithGolden(image.view(), "t", {}, paths).status,
              GoldenResult::Status::MissingBaseline);
    for (int x = 0; x < 100; ++x) {
        image.pixel(x, 10)[1] = static_cast<std::uint8_t>(image.pixel(x, 10)[1] + 5);
    }
    const GoldenResult result = compareWithGolden(image.view(), "t", {}, paths);
    EXPECT_EQ(result.status, GoldenResult::Status::Match) << result.message;
    EXPECT_EQ(result.maxDelta, 5);
    EXPECT_EQ(result.failingPixels, 0u);
}

TEST_F(GoldenImageTest, FailingFractionIsBounded) {
    Image image = gradient(100, 100); // 10 000 pixels: 0.1 % is 10
    ASSERT_EQ(compareWithGolden(image.view(), "f", {}, paths).status,
              GoldenResult::Status::MissingBaseline);
    for (int x = 0; x < 10; ++x) {
        image.pixel(x, 50)[2] = 0; // delta 128
    }
    GoldenResult result = compareWithGolden(image.view(), "f", {}, paths);
    EXPECT_EQ(result.status, GoldenResult::Status::Match) << result.message;
    EXPECT_EQ(result.failingPixels, 10u);

    image.pixel(10, 50)[2] = 0; // the eleventh tips it over
    result = compareWithGolden(image.view(), "f", {}, paths);
    EXPECT_EQ(result.status, GoldenResult::Status::Mismatch);
    EXPECT_EQ(result.failingPixels, 11u);
    ASSERT_TRUE(std::filesystem::exists(result.actual));
    ASSERT_TRUE(std::filesystem::exists(result.diff));
    const Image diff = readImageFile(result.diff);
    EXPECT_EQ(diff.view().pixel(10, 50)[0], 255); // red where it failed
    EXPECT_EQ(diff.view().pixel(10, 50)[1], 0);
    EXPECT_EQ(diff.view().pixel(60, 60)[0], 0); // black where equal
    const Image actual = readImageFile(result.actual);
    EXPECT_EQ(actual.view().pixel(10, 50)[2], 0);
}

TEST_F(GoldenImageTest, BaselinesSayWhichDriverMadeThem) {
    const std::string llvmpipe = "llvmpipe (LLVM 15.0.6, 256 bits) | Mesa 22.3.6";
    const std::string nvidia = "NVIDIA H100 PCIe/PCIe/SSE2 | 550.54.15";
    GoldenPaths made = GoldenPaths::forDriver(paths.baselines, paths.output, llvmpipe);
    Image image = gradient(20, 20);
    ASSERT_EQ(compareWithGolden(image.view(), "d", {}, made).status,
              GoldenResult::Status::MissingBaseline);
    EXPECT_EQ(baselineDriver(paths.baselines), llvmpipe) << "the first baseline records it";

    // Another driver's mismatch names both.
    for (int x = 0; x < 20; ++x) {
        image.pixel(x, 3)[0] = 0;
    }
    const GoldenPaths other = GoldenPaths::forDriver(paths.baselines, paths.output, nvidia);
    EXPECT_EQ(other.baselines, paths.baselines) << "no nvidia/ folder: the default baselines";
    const GoldenResult mismatch = compareWithGolden(image.view(), "d", {}, other);
    ASSERT_EQ(mismatch.status, GoldenResult::Status::Mismatch);
    EXPECT_NE(mismatch.message.find("made on " + llvmpipe), std::string::npos) << mismatch.message;
    EXPECT_NE(mismatch.message.find("this run is on " + nvidia), std::string::npos);
    // The same driver's mismatch does not blame the driver.
    EXPECT_EQ(compareWithGolden(image.view(), "d", {}, made).message.find("made on"),
              std::string::npos);

    // With its own folder, a driver compares with its own baselines.
    std::filesystem::create_directories(paths.baselines / "nvidia");
    const GoldenPaths own = GoldenPaths::forDriver(paths.baselines, paths.output, nvidia);
    EXPECT_EQ(own.baselines, paths.baselines / "nvidia");
    EXPECT_EQ(GoldenPaths::forDriver(paths.baselines, paths.output, llvmpipe).baselines,
              paths.baselines);
}

TEST_F(GoldenImageTest, SizeChangeIsAMismatch) {
    ASSERT_EQ(compareWithGolden(gradient(20, 20).view(), "s", {}, paths).status,
              GoldenResult::Status::MissingBaseline);
    const GoldenResult result = compareWithGolden(gradient(20, 21).view(), "s", {}, paths);
    EXPECT_EQ(result.status, GoldenResult::Status::SizeMismatch);
    EXPECT_TRUE(std::filesystem::exists(result.actual));
}

TEST_F(GoldenImageTest, RowOrderOfTheViewIsHonoured) {
    const Image image = gradient(16, 8);
    ASSERT_EQ(compareWithGolden(image.view(), "r", {}, paths).status,
              GoldenResult::Status::MissingBaseline);
    // The same picture stored bottom-up must match the top-down baseline.
    Image flipped(16, 8, PixelFormat::RGBA8);
    for (int y = 0; y < 8; ++y) {
        std::copy_n(image.view().row(y), 16 * 4, flipped.row(7 - y));
    }
    ImageView bottomUp = flipped.view();
    bottomUp.rowOrder = RowOrder::BottomUp;
    EXPECT_EQ(compareWithGolden(bottomUp, "r", {}, paths).status, GoldenResult::Status::Match);
}

} // namespace
} // namespace marion::test
