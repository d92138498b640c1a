#include "TestSupport.h"

#include <marion/core/Error.h>
#include <marion/data/Manifest.h>

#include <gtest/gtest.h>

namespace marion {
namespace {

Manifest parse(const std::string& json) {
    return parseManifest(json, "/cells/a", "test.json");
}

TEST(ManifestTest, TheIssueExampleParsesWithDefaultsAndResolvedPaths) {
    const Manifest manifest = readManifest(test::testData("manifests/valid/cell06.json"));
    EXPECT_EQ(manifest.name, "cell06");
    ASSERT_TRUE(manifest.voxelSizeUm);
    EXPECT_FLOAT_EQ(manifest.voxelSizeUm->z, 0.29f);
    ASSERT_EQ(manifest.layers.size(), 5u);
    const LayerSpec* mito = manifest.find("mitochondria");
    ASSERT_NE(mito, nullptr);
    EXPECT_EQ(mito->kind, LayerKind::Fibres);
    EXPECT_EQ(mito->source.kind, SourceKind::Volume);
    EXPECT_EQ(mito->source.channel, 2);
    EXPECT_EQ(mito->source.path,
              test::testData("manifests/valid/cell06.ome.tif").lexically_normal());
    EXPECT_FALSE(mito->recipe.threshold) << "Otsu by default";
    EXPECT_GT(mito->recipe.upsampleUm, 0.0f);
    const LayerSpec* tubes = manifest.find("microtubules");
    EXPECT_EQ(tubes->source.units, SourceUnits::Voxel);
    EXPECT_EQ(manifest.find("dna")->kind, LayerKind::Volume);
    EXPECT_EQ(manifest.find("golgi"), nullptr);
}

TEST(ManifestTest, ProcessOverridesTheDefaults) {
    const Manifest manifest = readManifest(test::testData("manifests/valid/processed.json"));
    const Recipe& membrane = manifest.layers[0].recipe;
    EXPECT_EQ(membrane.threshold, 127.0);
    EXPECT_EQ(membrane.smoothingUm, glm::vec3(0.1f, 0.1f, 0.3f));
    EXPECT_FLOAT_EQ(membrane.isoValue, 0.4f);
    EXPECT_FALSE(membrane.keepLargest);
    EXPECT_EQ(membrane.targetTriangles, 20000u);
    EXPECT_EQ(manifest.layers[0].source.kind, SourceKind::Slices);
    EXPECT_EQ(manifest.layers[1].source.path, "/data/mito.tif") << "absolute paths stay";
    EXPECT_EQ(manifest.layers[1].recipe.smoothingUm, glm::vec3(0.05f))
        << "a scalar sigma is isotropic";
    EXPECT_FLOAT_EQ(manifest.layers[1].recipe.minLengthUm, 0.5f);
}

TEST(ManifestTest, ErrorsNameTheEntry) {
    const struct {
        const char* json;
        const char* where;
        const char* why;
    } cases[] = {
        {R"({"name": "x", "layers": [{"name": "a", "kind": "surface", "source": {"volume": "a.tif"}, "process": {"treshold": 3}}]})",
         "layers[0].process.treshold", "unknown key"},
        {R"({"name": "x", "layers": [{"name": "a", "kind": "surface", "source": {"volume": "a.tif", "channel": 2.5}}]})",
         "layers[0].source.channel", "whole number"},
        {R"({"name": "x", "layers": [{"name": "a", "kind": "surface", "source": {"volume": "a.tif"}}, {"name": "a", "kind": "volume", "source": {"volume": "b.tif"}}]})",
         "layers[1].name", "two layers"},
        {R"({"name": "x", "layers": [{"name": "a", "kind": "fibres", "source": {"fibres": "a.vtk", "units": "voxel"}}]})",
         "layers[0].source.units", "voxel_size_um"},
        {R"({"name": "x", "voxel_size_um": [1, "a", 1], "layers": []})", "voxel_size_um[1]",
         "number"},
        {R"({"name": "x", "layers": [{"name": "a", "kind": "volume", "source": {"mesh": "a.obj"}}]})",
         "layers[0].source", "cannot be made"},
        {R"({"name": "x"})", "top level", "layers"},
        {R"({"name": "x", "layers": [)", "byte", "not valid JSON"},
        // Found by tests/fuzz: a number beyond a double is not valid JSON
        // either, not an exception of another type.
        {R"({"name":"c","layers":[1e999]})", "top level", "number overflow"},
    };
    for (const auto& c : cases) {
        try {
            (void)parse(c.json);
            ADD_FAILURE() << "accepted " << c.json;
        } catch (const DataFileError& error) {
            EXPECT_EQ(error.file(), "test.json");
            EXPECT_NE(error.where().find(c.where), std::string::npos) << error.what();
            EXPECT_NE(error.why().find(c.why), std::string::npos) << error.what();
        }
    }
}

TEST(ManifestTest, TheParserAgreesWithTheSchemaFixtures) {
    // tests/schema/check_manifest_schema.py holds the schema to the same files.
    for (const auto& [folder, valid] : {std::pair{"valid", true}, std::pair{"invalid", false},
                                        std::pair{"invalid-semantic", false}}) {
        int count = 0;
        for (const auto& entry : std::filesystem::directory_iterator(
                 test::testData(std::string("manifests/") + folder))) {
            ++count;
            try {
                (void)readManifest(entry.path());
                EXPECT_TRUE(valid) << entry.path() << " was accepted";
            } catch (const DataFileError& error) {
                EXPECT_FALSE(valid) << entry.path() << ": " << error.what();
                EXPECT_NE(std::string(error.what()).find(entry.path().filename().string()),
                          std::string::npos);
            }
        }
        EXPECT_GT(count, 1) << folder;
    }
}

TEST(ManifestTest, MissingFileIsAnIoError) {
    EXPECT_THROW((void)readManifest("/nonexistent/cell.json"), IoError);
}

TEST(ManifestTest, CanonicalRecipeChangesWithEveryParameter) {
    const Manifest a = parse(
        R"({"name": "x", "layers": [{"name": "m", "kind": "surface", "source": {"volume": "a.tif"}}]})");
    const Manifest b = parse(
        R"({"name": "x", "layers": [{"name": "m", "kind": "surface", "source": {"volume": "a.tif"}, "process": {"iso_value": 0.51}}]})");
    const Manifest c = parse(
        R"({"name": "y", "layers": [{"name": "m", "kind": "surface", "source": {"volume": "a.tif", "channel": 0}}]})");
    EXPECT_NE(canonicalRecipe(a.layers[0]), canonicalRecipe(b.layers[0]));
    EXPECT_EQ(canonicalRecipe(a.layers[0]), canonicalRecipe(c.layers[0]))
        << "defaults spelled out are the same recipe";
}

} // namespace
} // namespace marion
