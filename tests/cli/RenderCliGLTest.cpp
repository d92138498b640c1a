// marion-render and marion-data as a user runs them.
#include "TestSupport.h"

#include <marion/codec/ImageCodec.h>
#include <marion/core/FileIo.h>

#include <gtest/gtest.h>

#include <cmath>

namespace marion {
namespace {

TEST(RenderCliGLTest, WritesAnUprightJpegOfTheAskedSize) {
    test::ScratchDir scratch;
    const auto out = scratch.path() / "sphere.jpg";
    const auto result = test::runProcess({MARION_RENDER_EXE, "--sphere", "--width", "640",
                                          "--height", "360", "--out", out.string()});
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
        {{"--preset", "best", "--out", jpg}, 2, "low, medium or high"},
        {{"--preset", "low", "--out", jpg}, 1, "the sphere has none"},
    };
    for (const auto& c : cases) {
        std::vector<std::string> command{MARION_RENDER_EXE, "--sphere"};
        command.insert(command.end(), c.arguments.begin(), c.arguments.end());
        const auto result = test::runProcess(command);
        EXPECT_EQ(result.exitCode, c.exitCode) << result.output;
        EXPECT_NE(result.output.find(c.says), std::string::npos) << result.output;
    }
    EXPECT_FALSE(std::filesystem::exists(jpg));
}

TEST(RenderCliGLTest, APresetRendersTheAskedSizeAtItsJpegQualityUnlessOneIsGiven) {
    test::ScratchDir scratch;
    const auto render = [&](const std::string& name, std::vector<std::string> extra) {
        const auto out = scratch.path() / name;
        std::vector<std::string> command{MARION_RENDER_EXE, "--width=128", "--height=72",
                                         "--preset=low",    "--out",       out.string()};
        command.insert(command.end(), extra.begin(), extra.end());
        const auto result = test::runProcess(command);
        EXPECT_EQ(result.exitCode, 0) << result.output;
        return readFileBytes(out);
    };
    const auto preset = render("low.jpg", {});
    const auto same = render("low-75.jpg", {"--quality", "75"}); // low's JPEG quality
    const auto given = render("low-98.jpg", {"--quality", "98"});
    EXPECT_EQ(preset, same);
    EXPECT_GT(given.size(), preset.size());
    const Image image = readImageFile(scratch.path() / "low.jpg");
    EXPECT_EQ(image.width(), 128);
    EXPECT_EQ(image.height(), 72);
}

TEST(RenderCliGLTest, LoadsTheScenesItIsGivenAndRefusesOnesThatAreNot) {
    test::ScratchDir scratch;
    const std::string png = (scratch.path() / "x.png").string();
    const auto refused =
        test::runProcess({MARION_RENDER_EXE, "--render-scene",
                          MARION_TEST_PLUGIN_DIR "/marion-test-throwing-scene.so", "--out", png});
    EXPECT_EQ(refused.exitCode, 1) << refused.output;
    EXPECT_NE(refused.output.find("failed to initialise: this test scene refuses to start"),
              std::string::npos)
        << refused.output;
    EXPECT_FALSE(std::filesystem::exists(png));

    // The variant build declares another default background.
    const auto listed = test::runProcess({MARION_RENDER_EXE, "--list-parameters", "--render-scene",
                                          MARION_TEST_PLUGIN_DIR "/marion-cell-render-variant.so"});
    ASSERT_EQ(listed.exitCode, 0) << listed.output;
    EXPECT_NE(listed.output.find("0.86"), std::string::npos) << listed.output;
}

TEST(RenderCliGLTest, RendersEveryFrameOfAStory) {
    test::ScratchDir scratch;
    (void)scratch.write("wide.json", R"({"name": "wide",
        "camera": {"eye": [0, -40, 10], "target": [0, 0, 0], "fov_deg": 40},
        "parameters": {"effects.background": "#000000"}})");
    (void)scratch.write("close.json", R"({"name": "close",
        "camera": {"eye": [25, 0, 5], "target": [0, 0, 0], "fov_deg": 30},
        "parameters": {"membrane.visible": false, "effects.background": "#ffffff"}})");
    const auto story = scratch.write("tour.json", R"({"name": "tour", "steps": [
        {"preset": "wide"}, {"preset": "close", "transition": 0.5, "easing": "linear"}]})");
    // Another story in the same folder is read as a story, not as a preset.
    (void)scratch.write("back.json", R"({"name": "back", "steps": [
        {"preset": "close"}, {"preset": "wide", "transition": 2}]})");
    const auto out = scratch.path() / "frames";
    const auto result =
        test::runProcess({MARION_RENDER_EXE, "--story", story.string(), "--fps", "4", "--width",
                          "64", "--height", "36", "--out", out.string(), "--no-cache"});
    ASSERT_EQ(result.exitCode, 0) << result.output;
    EXPECT_NE(result.output.find("wrote 3 frames of \"tour\""), std::string::npos) << result.output;
    // t = 0, 0.25, 0.5: the background goes from black through grey to white.
    std::vector<float> corners;
    for (int i = 0; i < 3; ++i) {
        char name[32];
        std::snprintf(name, sizeof name, "frame-%05d.png", i);
        const Image frame = readImageFile(out / name);
        ASSERT_EQ(frame.width(), 64);
        corners.push_back(static_cast<float>(frame.bytes()[0]));
    }
    EXPECT_LT(corners[0], 10.0f);
    EXPECT_GT(corners[1], 100.0f);
    EXPECT_LT(corners[1], 230.0f);
    EXPECT_GT(corners[2], 245.0f);
    EXPECT_FALSE(std::filesystem::exists(out / "frame-00003.png"));
    if (result.output.find("no ffmpeg on PATH") == std::string::npos) {
        EXPECT_GT(std::filesystem::file_size(out / "tour.mp4"), 0u) << result.output;
    }

    // A story naming a preset that is not there: refused before any frame.
    const auto broken = scratch.write("broken/story.json", R"({"steps": [{"preset": "nowhere"}]})");
    const auto refused = test::runProcess({MARION_RENDER_EXE, "--story", broken.string(), "--out",
                                           (scratch.path() / "none").string()});
    EXPECT_EQ(refused.exitCode, 1) << refused.output;
    EXPECT_NE(refused.output.find("no preset \"nowhere\""), std::string::npos) << refused.output;
    EXPECT_FALSE(std::filesystem::exists(scratch.path() / "none"));
}

// A tiny cell: one ball surface from PNG slices and two fibres.
std::filesystem::path tinyCell(const test::ScratchDir& scratch) {
    const auto folder = scratch.path() / "ball";
    std::filesystem::create_directories(folder);
    for (int z = 0; z < 24; ++z) {
        Image slice(24, 24, PixelFormat::Gray8);
        for (int y = 0; y < 24; ++y) {
            for (int x = 0; x < 24; ++x) {
                slice.pixel(x, y)[0] = std::hypot(x - 12.0, y - 12.0, z - 12.0) < 8.0 ? 255 : 0;
            }
        }
        writeImageFile(folder / ("z" + std::to_string(z) + ".png"), slice.view());
    }
    (void)scratch.write("tubes.txt", "0 0 0\n1 1 1\n\n1 0 0\n2 0 0\n");
    return scratch.write("cell.json",
                         R"({"name": "tiny", "voxel_size_um": [0.1, 0.1, 0.1], "layers": [
        {"name": "ball", "kind": "surface", "source": {"slices": "ball"}},
        {"name": "tubes", "kind": "fibres", "source": {"fibres": "tubes.txt"}}]})");
}

TEST(RenderCliGLTest, RendersAManifestWithSettingsAndAReport) {
    test::ScratchDir scratch;
    const auto manifest = tinyCell(scratch);
    const auto out = scratch.path() / "cell.png";
    const auto report = scratch.path() / "report.json";
    const auto result =
        test::runProcess({MARION_RENDER_EXE, "--manifest", manifest.string(), "--no-cache",
                          "--width", "96", "--height", "64", "--set", "ball.opacity=0.8", "--set",
                          "effects.fog=0", "--report", report.string(), "--out", out.string()});
    ASSERT_EQ(result.exitCode, 0) << result.output;
    EXPECT_EQ(readImageFile(out).width(), 96);
    const std::string json = readFileText(report);
    EXPECT_NE(json.find("\"ball.surface\""), std::string::npos) << json;
    EXPECT_NE(json.find("\"total_ms\""), std::string::npos) << json;
    EXPECT_NE(json.find("\"gpu_ms\""), std::string::npos) << json;

    const auto bad =
        test::runProcess({MARION_RENDER_EXE, "--manifest", manifest.string(), "--no-cache", "--set",
                          "ball.opacity=3", "--out", out.string()});
    EXPECT_EQ(bad.exitCode, 1);
    EXPECT_NE(bad.output.find("ball.opacity"), std::string::npos) << bad.output;
    const auto unknown =
        test::runProcess({MARION_RENDER_EXE, "--manifest", manifest.string(), "--no-cache", "--set",
                          "bal.opacity=0.5", "--out", out.string()});
    EXPECT_EQ(unknown.exitCode, 1);
    EXPECT_NE(unknown.output.find("did you mean \"ball.opacity\""), std::string::npos)
        << unknown.output;
    const auto camera =
        test::runProcess({MARION_RENDER_EXE, "--manifest", manifest.string(), "--no-cache",
                          "--camera-eye", "1,2", "--out", out.string()});
    EXPECT_EQ(camera.exitCode, 2);
    EXPECT_NE(camera.output.find("camera-eye"), std::string::npos) << camera.output;
}

TEST(RenderCliGLTest, ListsTheParametersOfTheManifestsLayers) {
    test::ScratchDir scratch;
    const auto manifest = tinyCell(scratch);
    const auto result =
        test::runProcess({MARION_RENDER_EXE, "--manifest", manifest.string(), "--list-parameters"});
    ASSERT_EQ(result.exitCode, 0) << result.output;
    for (const char* name : {"\"ball.visible\"", "\"ball.fresnel\"", "\"tubes.blur_radius\"",
                             "\"effects.fog\"", "\"effects.ambient_occlusion\""}) {
        EXPECT_NE(result.output.find(name), std::string::npos) << name;
    }
    EXPECT_EQ(result.output.find("mitochondria"), std::string::npos)
        << "the parameters come from this manifest's layers, not the built-in cell's";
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
