#include "GoldenImage.h"

#include <marion/codec/ImageCodec.h>
#include <marion/core/Error.h>
#include <marion/gl/Context.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <sstream>

#ifndef MARION_GOLDEN_BASELINE_DIR
#error "MARION_GOLDEN_BASELINE_DIR must name tests/golden/baselines"
#endif
#ifndef MARION_GOLDEN_OUTPUT_DIR
#error "MARION_GOLDEN_OUTPUT_DIR must name the build's golden output folder"
#endif

namespace marion::test {
namespace {

bool envFlag(const char* name) {
    const char* value = std::getenv(name);
    return value != nullptr && *value != '\0' && std::strcmp(value, "0") != 0;
}

void writePng(const std::filesystem::path& path, const ImageView& image) {
    std::filesystem::create_directories(path.parent_path());
    writeImageFile(path, image);
}

// The renderer's first word in lower case: "llvmpipe", "nvidia".
std::string familyOf(const std::string& driver) {
    std::string family;
    for (const char c : driver) {
        if (std::isalnum(static_cast<unsigned char>(c)) == 0) {
            break;
        }
        family += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    }
    return family;
}

} // namespace

std::string baselineDriver(const std::filesystem::path& baselines) {
    std::ifstream in(baselines / "DRIVER");
    std::string line;
    std::getline(in, line);
    return line;
}

GoldenPaths GoldenPaths::standard() {
    std::string driver;
    if (const Context* context = Context::current()) {
        driver = context->device().renderer + " | " + context->device().driver;
    }
    return forDriver(MARION_GOLDEN_BASELINE_DIR, MARION_GOLDEN_OUTPUT_DIR, std::move(driver));
}

GoldenPaths GoldenPaths::forDriver(std::filesystem::path baselines, std::filesystem::path output,
                                   std::string driver) {
    GoldenPaths paths{std::move(baselines), std::move(output), std::move(driver)};
    const std::string family = familyOf(paths.driver);
    if (!family.empty() && familyOf(baselineDriver(paths.baselines)) != family &&
        std::filesystem::is_directory(paths.baselines / family)) {
        paths.baselines /= family;
    }
    return paths;
}

GoldenResult compareWithGolden(const ImageView& image, std::string_view name,
                               const GoldenTolerance& tolerance, const GoldenPaths& paths) {
    GoldenResult result;
    const std::string file = std::string(name) + ".png";
    result.baseline = paths.baselines / file;
    if (image.format != PixelFormat::RGBA8) {
        throw ImageError("golden images are compared as RGBA8");
    }
    const Image actual = Image::copyOf(image);

    if (!std::filesystem::exists(result.baseline)) {
        writePng(result.baseline, actual.view());
        if (!paths.driver.empty() && baselineDriver(paths.baselines).empty()) {
            std::ofstream(paths.baselines / "DRIVER") << paths.driver << "\n";
        }
        result.status = GoldenResult::Status::MissingBaseline;
        result.actual = result.baseline;
        result.message = "no baseline " + result.baseline.string() +
                         "; wrote the actual image there: look at it, then commit it";
        return result;
    }

    const Image baseline = readImageFile(result.baseline);
    result.actual = paths.output / (std::string(name) + ".actual.png");
    if (baseline.width() != actual.width() || baseline.height() != actual.height()) {
        writePng(result.actual, actual.view());
        result.status = GoldenResult::Status::SizeMismatch;
        result.message =
            "size " + std::to_string(actual.width()) + "x" + std::to_string(actual.height()) +
            " differs from the baseline's " + std::to_string(baseline.width()) + "x" +
            std::to_string(baseline.height()) + "; actual saved as " + result.actual.string();
        return result;
    }

    Image diff(actual.width(), actual.height(), PixelFormat::RGBA8);
    const ImageView a = actual.view();
    const ImageView b = baseline.view();
    for (int y = 0; y < actual.height(); ++y) {
        for (int x = 0; x < actual.width(); ++x) {
            const std::uint8_t* pa = a.pixel(x, y);
            const std::uint8_t* pb = b.pixel(x, y);
            int delta = 0;
            for (int c = 0; c < 4; ++c) {
                delta = std::max(delta, std::abs(int{pa[c]} - int{pb[c]}));
            }
            result.maxDelta = std::max(result.maxDelta, delta);
            std::uint8_t* pd = diff.pixel(x, y);
            if (delta > tolerance.maxChannelDelta) {
                ++result.failingPixels;
                pd[0] = 255;
                pd[1] = 0;
                pd[2] = 0;
            } else {
                // Differences within tolerance, amplified so they can be seen.
                const auto shade = static_cast<std::uint8_t>(std::min(255, delta * 40));
                pd[0] = pd[1] = pd[2] = shade;
            }
            pd[3] = 255;
        }
    }
    const auto pixels = static_cast<double>(actual.width()) * actual.height();
    result.failingFraction = static_cast<double>(result.failingPixels) / pixels;
    std::ostringstream summary;
    summary << "max channel delta " << result.maxDelta << " (tolerance "
            << tolerance.maxChannelDelta << "), " << result.failingPixels << " pixels ("
            << result.failingFraction * 100.0 << " %) over it (allowed "
            << tolerance.maxFailingFraction * 100.0 << " %)";
    if (result.failingFraction <= tolerance.maxFailingFraction) {
        result.status = GoldenResult::Status::Match;
        result.message = summary.str();
        return result;
    }
    result.status = GoldenResult::Status::Mismatch;
    result.diff = paths.output / (std::string(name) + ".diff.png");
    writePng(result.actual, actual.view());
    writePng(result.diff, diff.view());
    result.message =
        summary.str() + "; actual " + result.actual.string() + ", diff " + result.diff.string();
    if (const std::string made = baselineDriver(paths.baselines);
        !paths.driver.empty() && made != paths.driver) {
        result.message += "; the baseline was made on " +
                          (made.empty() ? "an unnamed driver" : made) + ", this run is on " +
                          paths.driver + " (a driver's own baselines go in " +
                          (paths.baselines / familyOf(paths.driver)).string() + "/)";
    }
    return result;
}

::testing::AssertionResult matchesGolden(const ImageView& image, std::string_view name,
                                         const GoldenTolerance& tolerance) {
    GoldenResult result = compareWithGolden(image, name, tolerance);
    if (result.status == GoldenResult::Status::Match) {
        if (envFlag("MARION_GOLDEN_VERBOSE")) {
            std::cout << "[golden] " << name << ": " << result.message << "\n";
        }
        return ::testing::AssertionSuccess();
    }
    if (result.status == GoldenResult::Status::Mismatch && envFlag("MARION_GOLDEN_UPDATE")) {
        writePng(result.baseline, Image::copyOf(image).view());
        return ::testing::AssertionFailure()
               << "golden " << name << ": baseline rewritten (MARION_GOLDEN_UPDATE); "
               << result.message;
    }
    return ::testing::AssertionFailure() << "golden " << name << ": " << result.message;
}

} // namespace marion::test
