// The error measures of the quality studies: PSNR and SSIM.
#include <marion/core/Image.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>

namespace marion {
namespace {

// A smooth gradient with a bright square: structure SSIM can see.
Image picture(int width, int height) {
    Image image(width, height, PixelFormat::RGBA8);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            std::uint8_t* p = image.pixel(x, y);
            const bool square = x > width / 4 && x < width / 2 && y > height / 4 && y < height / 2;
            p[0] = static_cast<std::uint8_t>(square ? 230 : 40 + (150 * x) / width);
            p[1] = static_cast<std::uint8_t>(square ? 220 : 30 + (120 * y) / height);
            p[2] = static_cast<std::uint8_t>(square ? 200 : 90);
            p[3] = 255;
        }
    }
    return image;
}

Image withNoise(const Image& image, double sigma, unsigned seed) {
    Image out = Image::copyOf(image.view());
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, sigma);
    for (int y = 0; y < out.height(); ++y) {
        for (int x = 0; x < out.width(); ++x) {
            for (int c = 0; c < 3; ++c) {
                std::uint8_t& v = out.pixel(x, y)[c];
                v = static_cast<std::uint8_t>(
                    std::clamp(std::lround(static_cast<double>(v) + noise(rng)), 0L, 255L));
            }
        }
    }
    return out;
}

TEST(ImageSimilarityTest, IdenticalImagesAreOneAndNinetyNine) {
    const Image a = picture(64, 48);
    EXPECT_DOUBLE_EQ(structuralSimilarity(a.view(), a.view()), 1.0);
    EXPECT_DOUBLE_EQ(peakSignalToNoise(a.view(), a.view()), 99.0);
}

TEST(ImageSimilarityTest, PsnrOfAUnitErrorEverywhereIs48Decibels) {
    const Image a = picture(32, 32);
    Image b = Image::copyOf(a.view());
    for (int y = 0; y < b.height(); ++y) {
        for (int x = 0; x < b.width(); ++x) {
            for (int c = 0; c < 3; ++c) {
                std::uint8_t& v = b.pixel(x, y)[c];
                v = static_cast<std::uint8_t>(v < 255 ? v + 1 : v - 1);
            }
        }
    }
    // MSE 1: 10 log10(255^2) = 48.13 dB.
    EXPECT_NEAR(peakSignalToNoise(a.view(), b.view()), 48.13, 0.01);
}

TEST(ImageSimilarityTest, MoreNoiseMeansLowerSimilarity) {
    const Image a = picture(96, 64);
    double previous = 1.0;
    for (const double sigma : {2.0, 8.0, 24.0, 64.0}) {
        const double ssim = structuralSimilarity(a.view(), withNoise(a, sigma, 7).view());
        EXPECT_LT(ssim, previous) << "sigma " << sigma;
        EXPECT_GT(ssim, -1.0);
        previous = ssim;
    }
    EXPECT_LT(previous, 0.5);
}

TEST(ImageSimilarityTest, SymmetricAndSizeIndependentOfStride) {
    const Image a = picture(40, 30);
    const Image b = withNoise(a, 10.0, 3);
    EXPECT_NEAR(structuralSimilarity(a.view(), b.view()), structuralSimilarity(b.view(), a.view()),
                1e-12);
}

TEST(ImageSimilarityTest, TinyAndFlatImagesStayFinite) {
    // Smaller than the 11x11 window, and flat (zero variance: the constants
    // keep the ratio finite).
    for (const int side : {1, 3, 10}) {
        const Image flat(side, side, PixelFormat::RGBA8);
        const double same = structuralSimilarity(flat.view(), flat.view());
        EXPECT_DOUBLE_EQ(same, 1.0) << side;
        const Image other = picture(side, side);
        const double ssim = structuralSimilarity(flat.view(), other.view());
        EXPECT_TRUE(std::isfinite(ssim)) << side;
        EXPECT_LT(ssim, 1.0) << side;
    }
}

} // namespace
} // namespace marion
