#pragma once
// Golden-image comparison (F3D's RenderTest, Filament's render-diff): a
// rendered image is compared with a reviewed baseline PNG. A missing
// baseline is written from the actual image and the test fails, so it can
// be reviewed and committed; a failed comparison saves the actual and a diff
// image next to the build. MARION_GOLDEN_VERBOSE=1 prints the deltas even on
// a pass, so thresholds can be seen not to be too loose; MARION_GOLDEN_UPDATE=1
// rewrites mismatching baselines after an intended change.
//
// Baselines say which driver made them: baselines/DRIVER holds its
// GL_RENDERER and driver. A run on another renderer compares with
// baselines/<family>/ when that folder exists (the renderer's first word in
// lower case: "nvidia", "llvmpipe"), else with the default baselines, and a
// mismatch then names both drivers: rasterisers differ in the last bits.

#include <marion/core/Image.h>

#include <gtest/gtest.h>

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>

namespace marion::test {

struct GoldenTolerance {
    int maxChannelDelta = 5;           // per channel, of 255
    double maxFailingFraction = 0.001; // of all pixels
};

struct GoldenPaths {
    std::filesystem::path baselines; // committed PNGs
    std::filesystem::path output;    // actual and diff images of failures
    // This run's renderer and driver ("GL_RENDERER | driver"), empty when
    // unknown: which baselines apply, and what a mismatch says.
    std::string driver;
    // The project's tests/golden/baselines and the build's golden output
    // folder, for the Marion context current on this thread.
    static GoldenPaths standard();
    // `baselines`, or its <family>/ folder when `driver` is of another
    // family than the one that made `baselines` and that folder exists.
    static GoldenPaths forDriver(std::filesystem::path baselines, std::filesystem::path output,
                                 std::string driver);
};

// The driver line a baselines folder was made with (its DRIVER file), empty
// when it has none.
[[nodiscard]] std::string baselineDriver(const std::filesystem::path& baselines);

struct GoldenResult {
    enum class Status { Match, Mismatch, MissingBaseline, SizeMismatch };
    Status status = Status::Match;
    int maxDelta = 0;
    std::size_t failingPixels = 0;
    double failingFraction = 0.0;
    std::filesystem::path baseline;
    std::filesystem::path actual; // written when not a match
    std::filesystem::path diff;   // written on a mismatch
    std::string message;
};

// Compares `image` with baseline `name`.png under `paths`.
[[nodiscard]] GoldenResult compareWithGolden(const ImageView& image, std::string_view name,
                                             const GoldenTolerance& tolerance = {},
                                             const GoldenPaths& paths = GoldenPaths::standard());

// For EXPECT_TRUE / ASSERT_TRUE: a success only when compareWithGolden matches.
[[nodiscard]] ::testing::AssertionResult
matchesGolden(const ImageView& image, std::string_view name, const GoldenTolerance& tolerance = {});

} // namespace marion::test
