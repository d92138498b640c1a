// The presets folder (pipeline/scene/PresetFolder.h): one rule telling view
// presets from stories, stories over the presets beside them, and every bad
// file (not JSON, neither kind, a duplicate name, an unknown view, an
// unreadable file or folder) named with the reason while the rest loads;
// with the previous read, a file's last good version serves on; a preview
// reads the folder as one write or removal would leave it, touching nothing.

#include "TestSupport.h"

#include <marion/core/Error.h>
#include <marion/scene/PresetFolder.h>

#include <gtest/gtest.h>

#include <fstream>

using namespace marion;

namespace {

std::shared_ptr<const ParameterSchema> presetFolderSchema() {
    auto s = std::make_shared<ParameterSchema>();
    s->add({"membrane.visible", ParameterType::Bool, 0, 1, true, "membrane", "show"});
    s->add({"effects.fog", ParameterType::Number, 0, 1, 0.0, "effects", "fog"});
    return s;
}

std::string presetJson(const std::string& name, double fog = 0.0) {
    return R"({"name": ")" + name +
           R"(", "camera": {"eye": [0, -30, 10], "target": [0, 0, 0]},
              "parameters": {"effects.fog": )" +
           std::to_string(fog) + "}}";
}

std::string storyJson(const std::string& name, const std::vector<std::string>& presets) {
    std::string steps;
    for (const std::string& preset : presets) {
        steps += (steps.empty() ? "" : ", ") + std::string(R"({"preset": ")") + preset +
                 R"(", "transition": 1, "hold": 1})";
    }
    return R"({"name": ")" + name + R"(", "steps": [)" + steps + "]}";
}

double fogOf(const ViewPreset& preset) {
    return std::get<double>(preset.parameters.at("effects.fog"));
}

// The error of `file` in `folder`, or empty.
std::string errorOfFile(const PresetFolder& folder, const std::string& file) {
    for (const PresetFolder::FileError& error : folder.errors()) {
        if (error.file == file) {
            return error.error;
        }
    }
    return {};
}

std::vector<std::string> viewNamesOf(const PresetFolder& folder) {
    std::vector<std::string> names;
    for (const ViewPreset& view : folder.views()) {
        names.push_back(view.name);
    }
    return names;
}

TEST(PresetFolderTest, ReadsPresetsAndTheStoriesOverThemInFileNameOrder) {
    test::ScratchDir scratch;
    // Written out of order: the folder is read in file-name order whatever
    // the directory lists first, and a story may sort before its presets.
    (void)scratch.write("b-close.json", presetJson("close", 0.5));
    (void)scratch.write("0-tour.json", storyJson("tour", {"wide", "close"}));
    (void)scratch.write("a-wide.json", presetJson("wide"));
    const PresetFolder folder = PresetFolder::read(scratch.path(), presetFolderSchema());
    EXPECT_TRUE(folder.errors().empty()) << folder.errors().front().error;
    EXPECT_EQ(viewNamesOf(folder), (std::vector<std::string>{"wide", "close"}));
    ASSERT_EQ(folder.stories().size(), 1u);
    const Story* tour = folder.story("tour");
    ASSERT_NE(tour, nullptr);
    EXPECT_EQ(folder.storyOfFile("0-tour.json"), tour);
    EXPECT_EQ(folder.storyOfFile("a-wide.json"), nullptr);
    EXPECT_DOUBLE_EQ(tour->duration(), 3.0);
    // The story's frames are those of the presets beside it.
    EXPECT_DOUBLE_EQ(tour->evaluate(3.0).parameters.number("effects.fog"), 0.5);
    EXPECT_DOUBLE_EQ(fogOf(*folder.view("close")), 0.5);
    EXPECT_EQ(folder.view("nope"), nullptr);
    EXPECT_EQ(folder.story("wide"), nullptr);
    EXPECT_NO_THROW(folder.throwOnErrors());
}

TEST(PresetFolderTest, AnEmptyFolderHoldsNothingAndIsNoError) {
    test::ScratchDir scratch;
    const PresetFolder empty = PresetFolder::read(scratch.path(), presetFolderSchema());
    EXPECT_TRUE(empty.views().empty());
    EXPECT_TRUE(empty.stories().empty());
    EXPECT_TRUE(empty.errors().empty());

    // Only *.json regular files directly inside are presets or stories.
    (void)scratch.write("README.md", "# not a preset");
    (void)scratch.write("wide.json.tmp", "{");
    (void)scratch.write("nested/deep.json", presetJson("deep"));
    std::filesystem::create_directories(scratch.path() / "folder.json");
    const PresetFolder others = PresetFolder::read(scratch.path(), presetFolderSchema());
    EXPECT_TRUE(others.views().empty());
    EXPECT_TRUE(others.errors().empty()) << others.errors().front().error;
}

TEST(PresetFolderTest, AFolderThatCannotBeListedIsAnErrorOfItsOwn) {
    test::ScratchDir scratch;
    const auto missing = scratch.path() / "missing";
    const PresetFolder folder = PresetFolder::read(missing, presetFolderSchema());
    EXPECT_TRUE(folder.views().empty());
    ASSERT_EQ(folder.errors().size(), 1u);
    EXPECT_EQ(folder.errors()[0].file, missing.string());
    EXPECT_NE(folder.errors()[0].error.find("cannot list the presets folder"), std::string::npos)
        << folder.errors()[0].error;
    try {
        folder.throwOnErrors();
        FAIL() << "no error for a missing folder";
    } catch (const ConfigError& error) {
        EXPECT_NE(std::string(error.what()).find(missing.string()), std::string::npos)
            << error.what();
    }
}

TEST(PresetFolderTest, AFileThatIsNeitherIsNamedWithWhyAndTheRestLoads) {
    test::ScratchDir scratch;
    (void)scratch.write("wide.json", presetJson("wide"));
    (void)scratch.write("nameonly.json", R"({"name": "x"})");
    (void)scratch.write("array.json", "[1, 2, 3]");
    (void)scratch.write("broken.json", R"({"name": "x", "camera": )");
    (void)scratch.write("empty.json", "");
    const PresetFolder folder = PresetFolder::read(scratch.path(), presetFolderSchema());
    EXPECT_EQ(viewNamesOf(folder), (std::vector<std::string>{"wide"}));
    EXPECT_TRUE(folder.stories().empty());
    const struct {
        const char* file;
        const char* says;
    } cases[] = {
        {"nameonly.json", "neither a view preset"},
        {"array.json", "a preset or story is a JSON object"},
        {"broken.json", "not valid JSON"},
        {"empty.json", "not valid JSON"},
    };
    for (const auto& c : cases) {
        const std::string error = errorOfFile(folder, c.file);
        EXPECT_EQ(error.rfind(std::string(c.file) + ": ", 0), 0u) << error;
        EXPECT_NE(error.find(c.says), std::string::npos) << c.file << ": " << error;
    }
    // In file-name order, one per bad file.
    ASSERT_EQ(folder.errors().size(), 4u);
    EXPECT_EQ(folder.errors()[0].file, "array.json");
    EXPECT_EQ(folder.errors()[3].file, "nameonly.json");
    try {
        folder.throwOnErrors();
        FAIL() << "no error for a folder with bad files";
    } catch (const ConfigError& error) {
        const std::string what = error.what();
        EXPECT_NE(what.find("4 files"), std::string::npos) << what;
        for (const auto& c : cases) {
            EXPECT_NE(what.find(c.file), std::string::npos) << what;
        }
    }
}

TEST(PresetFolderTest, ADuplicateNameIsRefusedNamingBothFiles) {
    test::ScratchDir scratch;
    (void)scratch.write("a.json", presetJson("wide", 0.1));
    (void)scratch.write("b.json", presetJson("wide", 0.9));
    (void)scratch.write("c.json", storyJson("tour", {"wide"}));
    (void)scratch.write("d.json", storyJson("tour", {"wide", "wide"}));
    // A preset and a story may share a name: renders name them apart.
    (void)scratch.write("e.json", storyJson("wide", {"wide"}));
    const PresetFolder folder = PresetFolder::read(scratch.path(), presetFolderSchema());
    ASSERT_EQ(folder.views().size(), 1u);
    EXPECT_DOUBLE_EQ(fogOf(*folder.view("wide")), 0.1);
    EXPECT_EQ(folder.stories().size(), 2u);
    EXPECT_EQ(folder.story("tour")->steps().size(), 1u);
    EXPECT_NE(folder.story("wide"), nullptr);
    EXPECT_EQ(errorOfFile(folder, "b.json"), "b.json: a.json already names a view preset \"wide\"");
    EXPECT_EQ(errorOfFile(folder, "d.json"), "d.json: c.json already names a story \"tour\"");
    EXPECT_EQ(folder.errors().size(), 2u);
}

TEST(PresetFolderTest, AStoryNamesThePresetsOfItsFolderOnly) {
    test::ScratchDir scratch;
    (void)scratch.write("wide.json", presetJson("wide"));
    (void)scratch.write("tour.json", storyJson("tour", {"wide", "nowhere"}));
    // A story is no preset: another story cannot name it as a step.
    (void)scratch.write("meta.json", storyJson("meta", {"tour"}));
    const PresetFolder folder = PresetFolder::read(scratch.path(), presetFolderSchema());
    EXPECT_TRUE(folder.stories().empty());
    const std::string tour = errorOfFile(folder, "tour.json");
    EXPECT_EQ(tour.rfind("tour.json: ", 0), 0u) << tour;
    EXPECT_NE(tour.find("no preset \"nowhere\" (known: wide)"), std::string::npos) << tour;
    EXPECT_NE(errorOfFile(folder, "meta.json").find("no preset \"tour\""), std::string::npos);
}

TEST(PresetFolderTest, AMalformedStoryIsNamedWithWhy) {
    test::ScratchDir scratch;
    (void)scratch.write("wide.json", presetJson("wide"));
    (void)scratch.write("numbered.json", R"({"name": 3, "steps": [{"preset": "wide"}]})");
    (void)scratch.write("nosteps.json", R"({"name": "tour", "steps": []})");
    (void)scratch.write("easing.json",
                        R"({"name": "e", "steps": [{"preset": "wide", "easing": "bounce"}]})");
    const PresetFolder folder = PresetFolder::read(scratch.path(), presetFolderSchema());
    EXPECT_TRUE(folder.stories().empty());
    EXPECT_EQ(errorOfFile(folder, "numbered.json"),
              "numbered.json: \"name\" must be a non-empty string");
    EXPECT_NE(errorOfFile(folder, "nosteps.json").find("no steps"), std::string::npos);
    EXPECT_NE(errorOfFile(folder, "easing.json").find("bounce"), std::string::npos);
}

TEST(PresetFolderTest, PresetsAreCheckedAgainstTheSchema) {
    test::ScratchDir scratch;
    (void)scratch.write("odd.json", R"({"name": "odd", "camera": {"eye": [0, -30, 10],
        "target": [0, 0, 0]}, "parameters": {"effects.nonsense": 1}})");
    (void)scratch.write("far.json", presetJson("far", 7.0));
    (void)scratch.write("blind.json",
                        R"({"name": "blind", "camera": {"eye": [0, 0, 0], "target": [0, 0, 0]}})");
    const PresetFolder folder = PresetFolder::read(scratch.path(), presetFolderSchema());
    EXPECT_TRUE(folder.views().empty());
    EXPECT_NE(errorOfFile(folder, "odd.json").find("effects.nonsense"), std::string::npos);
    EXPECT_NE(errorOfFile(folder, "far.json").find("effects.fog"), std::string::npos);
    EXPECT_NE(errorOfFile(folder, "blind.json").find("camera"), std::string::npos);
}

TEST(PresetFolderTest, UnicodeFileAndPresetNames) {
    test::ScratchDir scratch;
    const std::string view = "Zellkern – Übersicht";
    const std::string story = "Führung durch die Zelle 🔬";
    (void)scratch.write("übersicht.json", presetJson(view));
    (void)scratch.write("核.json", presetJson("核"));
    (void)scratch.write("führung.json", storyJson(story, {view, "核"}));
    // Escaped in the JSON: the same name.
    (void)scratch.write("escaped.json", R"({"name": "Zellkern \u2013 \u00dcbersicht",
        "camera": {"eye": [1, 2, 3], "target": [0, 0, 0]}})");
    (void)scratch.write("kaputt-ß.json", "{");
    const PresetFolder folder = PresetFolder::read(scratch.path(), presetFolderSchema());
    ASSERT_NE(folder.view(view), nullptr);
    ASSERT_NE(folder.view("核"), nullptr);
    ASSERT_NE(folder.story(story), nullptr);
    EXPECT_EQ(folder.storyOfFile("führung.json"), folder.story(story));
    EXPECT_EQ(folder.story(story)->steps()[0].preset, view);
    EXPECT_EQ(errorOfFile(folder, "übersicht.json"),
              "übersicht.json: escaped.json already names a view preset \"" + view + "\"");
    EXPECT_EQ(errorOfFile(folder, "kaputt-ß.json").rfind("kaputt-ß.json: not valid JSON", 0), 0u);
}

TEST(PresetFolderTest, AnUnreadableFileIsNamed) {
    test::ScratchDir scratch;
    const auto secret = scratch.write("secret.json", presetJson("secret"));
    (void)scratch.write("wide.json", presetJson("wide"));
    std::filesystem::permissions(secret, std::filesystem::perms::none);
    if (std::ifstream(secret).good()) {
        GTEST_SKIP() << "running with the rights to read any file (root)";
    }
    const PresetFolder folder = PresetFolder::read(scratch.path(), presetFolderSchema());
    std::filesystem::permissions(secret, std::filesystem::perms::owner_all);
    EXPECT_EQ(viewNamesOf(folder), (std::vector<std::string>{"wide"}));
    EXPECT_NE(errorOfFile(folder, "secret.json").find("secret.json"), std::string::npos);
}

TEST(PresetFolderTest, ALastGoodVersionServesOnWhenAFileBreaks) {
    test::ScratchDir scratch;
    (void)scratch.write("wide.json", presetJson("wide", 0.2));
    (void)scratch.write("side.json", presetJson("side"));
    (void)scratch.write("tour.json", storyJson("tour", {"wide"}));
    const auto schema = presetFolderSchema();
    const PresetFolder first = PresetFolder::read(scratch.path(), schema);
    ASSERT_TRUE(first.errors().empty());

    (void)scratch.write("wide.json", R"({"name": "wide", "camera": )");
    (void)scratch.write("tour.json", storyJson("tour", {"wide", "gone"}));
    std::filesystem::remove(scratch.path() / "side.json");
    const PresetFolder second = PresetFolder::read(scratch.path(), schema, &first);
    ASSERT_NE(second.view("wide"), nullptr);
    EXPECT_DOUBLE_EQ(fogOf(*second.view("wide")), 0.2);
    ASSERT_NE(second.story("tour"), nullptr);
    EXPECT_EQ(second.story("tour")->steps().size(), 1u);
    // A file that is gone is gone.
    EXPECT_EQ(second.view("side"), nullptr);
    const std::string wide = errorOfFile(second, "wide.json");
    EXPECT_NE(wide.find("not valid JSON"), std::string::npos) << wide;
    EXPECT_NE(wide.find("(its last good version serves on)"), std::string::npos) << wide;
    EXPECT_NE(errorOfFile(second, "tour.json").find("no preset \"gone\""), std::string::npos);

    // Still broken on the next read: the version that loaded last time is
    // still the last good one.
    const PresetFolder third = PresetFolder::read(scratch.path(), schema, &second);
    EXPECT_NE(third.view("wide"), nullptr);
    EXPECT_NE(third.story("tour"), nullptr);

    // Without a previous read nothing stands in for a bad file.
    const PresetFolder fresh = PresetFolder::read(scratch.path(), schema);
    EXPECT_EQ(fresh.view("wide"), nullptr);
    EXPECT_EQ(errorOfFile(fresh, "wide.json").find("last good version"), std::string::npos);

    // Fixed: the new version, and no error.
    (void)scratch.write("wide.json", presetJson("wide", 0.7));
    (void)scratch.write("tour.json", storyJson("tour", {"wide"}));
    const PresetFolder fixed = PresetFolder::read(scratch.path(), schema, &third);
    EXPECT_TRUE(fixed.errors().empty());
    EXPECT_DOUBLE_EQ(fogOf(*fixed.view("wide")), 0.7);
}

TEST(PresetFolderTest, ALastGoodVersionThatNoLongerFitsTheSchemaDoesNotServe) {
    test::ScratchDir scratch;
    (void)scratch.write("wide.json", presetJson("wide", 0.2));
    const PresetFolder first = PresetFolder::read(scratch.path(), presetFolderSchema());
    ASSERT_EQ(first.views().size(), 1u);
    (void)scratch.write("wide.json", "{");
    // The scene's schema changed meanwhile: it has no fog any more.
    auto without = std::make_shared<ParameterSchema>();
    without->add({"membrane.visible", ParameterType::Bool, 0, 1, true, "membrane", "show"});
    const PresetFolder second = PresetFolder::read(scratch.path(), without, &first);
    EXPECT_TRUE(second.views().empty());
    const std::string error = errorOfFile(second, "wide.json");
    EXPECT_NE(error.find("not valid JSON"), std::string::npos) << error;
    EXPECT_EQ(error.find("last good version"), std::string::npos) << error;
}

TEST(PresetFolderTest, AFileThatTurnsFromPresetIntoStoryIsReadAsWhatItIsNow) {
    test::ScratchDir scratch;
    (void)scratch.write("wide.json", presetJson("wide"));
    (void)scratch.write("thing.json", presetJson("thing"));
    const PresetFolder first = PresetFolder::read(scratch.path(), presetFolderSchema());
    (void)scratch.write("thing.json", storyJson("thing", {"wide"}));
    const PresetFolder second = PresetFolder::read(scratch.path(), presetFolderSchema(), &first);
    EXPECT_TRUE(second.errors().empty());
    EXPECT_EQ(second.view("thing"), nullptr);
    EXPECT_NE(second.story("thing"), nullptr);
    // Broken now: its last good version, a preset, serves on as a preset.
    (void)scratch.write("thing.json", "[");
    const PresetFolder third = PresetFolder::read(scratch.path(), presetFolderSchema(), &first);
    EXPECT_NE(third.view("thing"), nullptr);
    EXPECT_EQ(third.story("thing"), nullptr);
}

TEST(PresetFolderTest, EachNameKnowsItsFile) {
    test::ScratchDir scratch;
    (void)scratch.write("a-wide.json", presetJson("wide"));
    (void)scratch.write("tour.json", storyJson("tour", {"wide"}));
    (void)scratch.write("broken.json", "{");
    const PresetFolder folder = PresetFolder::read(scratch.path(), presetFolderSchema());
    EXPECT_EQ(folder.fileOfView("wide"), "a-wide.json");
    EXPECT_EQ(folder.fileOfStory("tour"), "tour.json");
    EXPECT_EQ(folder.fileOfView("tour"), "");
    EXPECT_EQ(folder.fileOfStory("wide"), "");
    ASSERT_NE(folder.errorOf("broken.json"), nullptr);
    EXPECT_NE(folder.errorOf("broken.json")->error.find("not valid JSON"), std::string::npos);
    EXPECT_EQ(folder.errorOf("tour.json"), nullptr);
}

TEST(PresetFolderTest, APreviewReadsTheFolderAsOneChangeWouldLeaveIt) {
    test::ScratchDir scratch;
    (void)scratch.write("a-wide.json", presetJson("wide"));
    (void)scratch.write("b-close.json", presetJson("close", 0.5));
    (void)scratch.write("tour.json", storyJson("tour", {"wide", "close"}));
    const auto schema = presetFolderSchema();

    // A new file is read in its place in file-name order, an existing one
    // with its new text; nothing is written.
    const PresetFolder added =
        PresetFolder::preview(scratch.path(), schema, {"0-near.json", presetJson("near", 0.25)});
    EXPECT_TRUE(added.errors().empty()) << added.errors().front().error;
    EXPECT_EQ(viewNamesOf(added), (std::vector<std::string>{"near", "wide", "close"}));
    EXPECT_FALSE(std::filesystem::exists(scratch.path() / "0-near.json"));
    const PresetFolder changed =
        PresetFolder::preview(scratch.path(), schema, {"b-close.json", presetJson("close", 0.75)});
    EXPECT_DOUBLE_EQ(fogOf(*changed.view("close")), 0.75);
    EXPECT_DOUBLE_EQ(fogOf(*PresetFolder::read(scratch.path(), schema).view("close")), 0.5);

    // Every rule of the folder holds for the change: the schema, a name
    // another file holds, the presets a story needs.
    const PresetFolder outOfRange =
        PresetFolder::preview(scratch.path(), schema, {"c.json", presetJson("far", 2.0)});
    ASSERT_NE(outOfRange.errorOf("c.json"), nullptr);
    EXPECT_NE(outOfRange.errorOf("c.json")->error.find("effects.fog"), std::string::npos);
    const PresetFolder taken =
        PresetFolder::preview(scratch.path(), schema, {"c.json", presetJson("wide")});
    ASSERT_NE(taken.errorOf("c.json"), nullptr);
    EXPECT_NE(taken.errorOf("c.json")->error.find("a-wide.json already names"), std::string::npos);
    const PresetFolder missing =
        PresetFolder::preview(scratch.path(), schema, {"s.json", storyJson("s", {"nowhere"})});
    ASSERT_NE(missing.errorOf("s.json"), nullptr);
    EXPECT_NE(missing.errorOf("s.json")->error.find("nowhere"), std::string::npos);

    // Removing a preset a story times breaks that story, and says so.
    const PresetFolder removed =
        PresetFolder::preview(scratch.path(), schema, {"b-close.json", std::nullopt});
    EXPECT_EQ(removed.view("close"), nullptr);
    EXPECT_EQ(removed.story("tour"), nullptr);
    ASSERT_NE(removed.errorOf("tour.json"), nullptr);
    EXPECT_NE(removed.errorOf("tour.json")->error.find("close"), std::string::npos);
    EXPECT_TRUE(std::filesystem::exists(scratch.path() / "b-close.json"));
}

} // namespace
