// marion-render and marion-data as a user runs them.
#include "TestSupport.h"

#include <marion/core/ImageCodec.h>

#include <gtest/gtest.h>

namespace marion {
namespace {

TEST(RenderCliGLTest, WritesAnUprightJpegOfTheAskedSize) {
    test::ScratchDir scratch;
    const auto out = scratch.path() / "sphere.jpg";
    const auto result = test::runProcess(
        {MARION_RENDER_EXE, "--width", "640", "--height", "360", "--out", out.string()});
    ASSERT_EQ(result.exitCode, 0) << result.output;
    const Image image = readImageFile(out);
    EXPECT_EQ(image.width(), 640);
    EXPECT_EQ(image.height(), 360);
    // Lit from the upper left: upright means the top of the sphere is brighter.
    EXPECT_GT(test::meanLuminance(image.view(), 280, 80, 360, 180),
              test::meanLuminance(image.view(), 280, 180, 360, 280));
}

TEST(RenderCliGLTest, WritesPng) {
    test::ScratchDir scratch;
    const auto out = scratch.path() / "sphere.png";
    const auto result = test::runProcess(
        {MARION_RENDER_EXE, "--width", "64", "--height", "32", "--out", out.string()});
    ASSERT_EQ(result.exitCode, 0) << result.output;
    EXPECT_EQ(readImageFile(out).width(), 64);
}

TEST(RenderCliGLTest, BadArgumentsSayWhatAndWhy) {
    test::ScratchDir scratch;
    const std::string jpg = (scratch.path() / "x.jpg").string();
    const struct {
        std::vector<std::string> arguments;
        int exitCode;
        const char* says;
    } cases[] = {
        {{"--width", "64"}, 2, "--out"},
        {{"--width", "abc", "--out", jpg}, 2, "width"},
        {{"--bogus", "--out", jpg}, 2, "bogus"},
        {{"--width", "0", "--out", jpg}, 1, "frame size"},
        {{"--quality", "0", "--out", jpg}, 1, "quality"},
        {{"--out", (scratch.path() / "x.gif").string()}, 1, ".png"},
        {{"--out", (scratch.path() / "missing/x.png").string()}, 1, "missing"},
        {{"--device", "99", "--out", jpg}, 1, "device"},
        {{"--shader-dir", "/nonexistent", "--out", jpg}, 1, "/nonexistent"},
    };
    for (const auto& c : cases) {
        std::vector<std::string> command{MARION_RENDER_EXE};
        command.insert(command.end(), c.arguments.begin(), c.arguments.end());
        const auto result = test::runProcess(command);
        EXPECT_EQ(result.exitCode, c.exitCode) << result.output;
        EXPECT_NE(result.output.find(c.says), std::string::npos) << result.output;
    }
    EXPECT_FALSE(std::filesystem::exists(jpg));
}

TEST(RenderCliGLTest, DataToolDescribesTheSphere) {
    const auto result = test::runProcess({MARION_DATA_EXE, "--sphere", "--subdivisions", "2"});
    ASSERT_EQ(result.exitCode, 0) << result.output;
    EXPECT_NE(result.output.find("vertices   162"), std::string::npos) << result.output;
    EXPECT_NE(result.output.find("triangles  320"), std::string::npos) << result.output;
    EXPECT_EQ(test::runProcess({MARION_DATA_EXE, "--sphere", "--subdivisions", "12"}).exitCode, 2);
}

} // namespace
} // namespace marion
