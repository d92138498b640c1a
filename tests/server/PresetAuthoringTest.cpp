// The studio's edits of the presets folder (PresetAuthoring.h) without HTTP:
// which names may become files, the ETag versions and their conditions, and
// that a refused edit leaves the folder exactly as it was.
#include "PresetAuthoring.h"
#include "TestSupport.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace marion::server {
namespace {

std::shared_ptr<const ParameterSchema> authoringSchema() {
    auto s = std::make_shared<ParameterSchema>();
    s->add({"effects.fog", ParameterType::Number, 0, 1, 0.0, "effects", "fog"});
    return s;
}

const std::string WIDE = R"({"camera": {"eye": [0, -30, 10], "target": [0, 0, 0]}})";

std::vector<std::string> folderFiles(const std::filesystem::path& folder) {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(folder)) {
        names.push_back(entry.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    return names;
}

std::string errorCodeOf(const EditAnswer& answer) {
    return nlohmann::json::parse(answer.body).value("error", "");
}

TEST(PresetAuthoringTest, NamesThatCouldLeaveTheFolderOrHideAreRefused) {
    const std::vector<std::string> refused = {"",
                                              ".",
                                              "..",
                                              "../up",
                                              ".hidden",
                                              "a/b",
                                              "a\\b",
                                              std::string("nul\0x", 5),
                                              "tab\t",
                                              std::string(101, 'x'),
                                              "\xff\xfe",
                                              "\xc0\xaf",
                                              "\xed\xa0\x80"};
    for (const std::string& name : refused) {
        EXPECT_FALSE(PresetAuthoring::whyNotAName(name).empty()) << name;
    }
    for (const std::string& name :
         std::vector<std::string>{"nucleus", "a.b", "Zellkern – nah 🔬", "tour 2", "x..y"}) {
        EXPECT_EQ(PresetAuthoring::whyNotAName(name), "") << name;
    }
    // The cap is on UTF-8 bytes: 25 four-byte characters fit, 26 do not.
    std::string emoji;
    for (int i = 0; i < 25; ++i) {
        emoji += "🔬";
    }
    EXPECT_EQ(PresetAuthoring::whyNotAName(emoji), "");
    EXPECT_NE(PresetAuthoring::whyNotAName(emoji + "🔬"), "");
}

TEST(PresetAuthoringTest, TheEtagIsAQuotedHashOfTheBytes) {
    const std::string etag = PresetAuthoring::etagOf("{}");
    EXPECT_EQ(etag.size(), 34u);
    EXPECT_EQ(etag.front(), '"');
    EXPECT_EQ(etag.back(), '"');
    EXPECT_EQ(PresetAuthoring::etagOf("{}"), etag);
    EXPECT_NE(PresetAuthoring::etagOf("{} "), etag);
}

TEST(PresetAuthoringTest, EachConditionGuardsItsCase) {
    test::ScratchDir scratch;
    PresetAuthoring authoring(scratch.path());
    const auto schema = authoringSchema();
    const EditAnswer created = authoring.put(AuthoredKind::ViewPreset, "wide", WIDE, {}, schema);
    ASSERT_EQ(created.status, 201) << created.body;
    EXPECT_TRUE(created.changed);
    EXPECT_EQ(folderFiles(scratch.path()), std::vector<std::string>{"wide.view.json"});
    const EditAnswer read = authoring.get(AuthoredKind::ViewPreset, "wide", schema);
    ASSERT_EQ(read.status, 200);
    EXPECT_EQ(read.etag, created.etag);
    EXPECT_EQ(nlohmann::json::parse(read.body)["name"], "wide");

    const auto put = [&](EditConditions conditions) {
        return authoring.put(AuthoredKind::ViewPreset, "wide", WIDE, conditions, schema);
    };
    EXPECT_EQ(put({}).status, 428);
    EXPECT_EQ(put({std::nullopt, "*"}).status, 412);
    EXPECT_EQ(put({"\"00000000000000000000000000000000\"", std::nullopt}).status, 412);
    // A weak tag never matches If-Match; a list matches when one does.
    EXPECT_EQ(put({"W/" + created.etag, std::nullopt}).status, 412);
    EXPECT_EQ(put({"\"x\", " + created.etag, std::nullopt}).status, 200);
    EXPECT_EQ(put({"*", std::nullopt}).status, 200);
    // A refusal changes nothing and says so.
    EXPECT_FALSE(put({}).changed);

    // Removing needs a version too, and then the file is gone.
    EXPECT_EQ(authoring.remove(AuthoredKind::ViewPreset, "wide", {}, schema).status, 428);
    EXPECT_EQ(
        authoring.remove(AuthoredKind::ViewPreset, "wide", {"*", std::nullopt}, schema).status,
        204);
    EXPECT_TRUE(folderFiles(scratch.path()).empty());
    EXPECT_EQ(authoring.get(AuthoredKind::ViewPreset, "wide", schema).status, 404);
    EXPECT_EQ(put({"*", std::nullopt}).status, 412); // If-Match of a file that is gone
}

TEST(PresetAuthoringTest, ARefusedWriteLeavesTheFolderAsItWas) {
    test::ScratchDir scratch;
    (void)scratch.write(
        "wide.json", R"({"name": "wide", "camera": {"eye": [0, -30, 10], "target": [0, 0, 0]}})");
    (void)scratch.write("tour.json", R"({"name": "tour", "steps": [{"preset": "wide"}]})");
    PresetAuthoring authoring(scratch.path());
    const auto schema = authoringSchema();
    const std::vector<std::string> before = folderFiles(scratch.path());
    const std::string story = authoring.get(AuthoredKind::Story, "tour", schema).body;

    const EditConditions update{"*", std::nullopt};
    const EditConditions create{std::nullopt, "*"};
    const auto bad = [&](AuthoredKind kind, const std::string& name, const std::string& body,
                         const EditConditions& conditions) {
        return errorCodeOf(authoring.put(kind, name, body, conditions, schema));
    };
    EXPECT_EQ(bad(AuthoredKind::Story, "tour", R"({"steps": [{"preset": "gone"}]})", update),
              "bad_body");
    EXPECT_EQ(bad(AuthoredKind::ViewPreset, "far",
                  R"({"camera": {"eye": [0, 0, 1], "target": [0, 0, 0]},
                      "parameters": {"effects.fog": 3}})",
                  create),
              "bad_body");
    EXPECT_EQ(bad(AuthoredKind::ViewPreset, "../far", WIDE, create), "bad_name");
    EXPECT_EQ(bad(AuthoredKind::ViewPreset, "far", std::string(70 * 1024, ' '), create),
              "too_large");
    // A preset the story times stays.
    const EditAnswer inUse =
        authoring.remove(AuthoredKind::ViewPreset, "wide", {"*", std::nullopt}, schema);
    EXPECT_EQ(inUse.status, 409);
    EXPECT_NE(inUse.body.find("\\\"tour\\\""), std::string::npos) << inUse.body;
    EXPECT_EQ(folderFiles(scratch.path()), before);
    EXPECT_EQ(authoring.get(AuthoredKind::Story, "tour", schema).body, story);
    // The hand-named file is the one edited.
    const EditAnswer edited =
        authoring.put(AuthoredKind::Story, "tour", R"({"steps": [{"preset": "wide", "hold": 2}]})",
                      {"*", std::nullopt}, schema);
    EXPECT_EQ(edited.status, 200) << edited.body;
    EXPECT_EQ(folderFiles(scratch.path()), before);
}

} // namespace
} // namespace marion::server
