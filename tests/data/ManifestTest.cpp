#include "TestSupport.h"

#include <marion/core/Error.h>
#include <marion/data/Manifest.h>

#include <gtest/gtest.h>

#include <algorithm>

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

namespace marion {
namespace {

// Membrane and nucleus from one stack, mitochondria from it too, a skeleton
// file and the DNA: the layers the cell-bounding keys refer to.
std::string cellManifest(const std::string& top, const std::string& membrane = "",
                         const std::string& nucleus = "", const std::string& fibres = "") {
    return R"({"name": "x", )" + top + R"( "layers": [
      {"name": "membrane", "kind": "surface", "source": {"volume": "c.tif", "channel": 0})" +
           membrane + R"(},
      {"name": "nucleus", "kind": "surface", "source": {"volume": "c.tif", "channel": 1})" +
           nucleus + R"(},
      {"name": "mito", "kind": "fibres", "source": {"volume": "c.tif", "channel": 2})" +
           fibres +
           R"(},
      {"name": "tubes", "kind": "fibres", "source": {"fibres": "t.txt"}},
      {"name": "dna", "kind": "volume", "source": {"volume": "c.tif", "channel": 3}}
    ]})";
}

Manifest parseCell(const std::string& json) {
    return parseManifest(json, "/data", "test.json");
}

TEST(ManifestTest, TheCellBoundsEveryOtherLayerUnlessItSaysOtherwise) {
    const Manifest m = parseCell(cellManifest(R"("cell": "membrane",)", "", R"(, "within": null)",
                                              R"(, "within": "nucleus", "within_margin_um": 0.5)"));
    EXPECT_EQ(m.cell, "membrane");
    EXPECT_EQ(m.find("membrane")->within, "");
    EXPECT_EQ(m.find("nucleus")->within, "");
    EXPECT_EQ(m.find("mito")->within, "nucleus");
    EXPECT_FLOAT_EQ(m.find("mito")->withinMarginUm, 0.5f);
    EXPECT_EQ(m.find("tubes")->within, "membrane");
    EXPECT_FLOAT_EQ(m.find("tubes")->withinMarginUm, 0.3f);
    EXPECT_EQ(m.find("dna")->within, "membrane");
    // Bounds come before what they bound.
    const std::vector<std::size_t> order = m.boundOrder();
    const auto position = [&](std::size_t layer) {
        return std::find(order.begin(), order.end(), layer) - order.begin();
    };
    EXPECT_LT(position(1), position(2));
    EXPECT_LT(position(0), position(3));
    // Without "cell" nothing is bounded, and the cache keys say so.
    const Manifest plain = parseCell(cellManifest(""));
    EXPECT_EQ(plain.find("tubes")->within, "");
    EXPECT_NE(canonicalRecipe(*plain.find("tubes")), canonicalRecipe(*m.find("tubes")));
}

TEST(ManifestTest, SelectionsAndSeeds) {
    const Manifest m = parseCell(cellManifest(
        "",
        R"(, "select": {"containing": "nucleus"}, "seeds": "nucleus", "process": {"watershed": "intensity"})",
        R"(, "select": "centre")"));
    EXPECT_EQ(m.find("membrane")->select.mode, SelectMode::Containing);
    EXPECT_EQ(m.find("membrane")->select.layer, "nucleus");
    EXPECT_EQ(m.find("membrane")->seeds, "nucleus");
    EXPECT_EQ(m.find("membrane")->recipe.watershed, WatershedField::Intensity);
    EXPECT_EQ(m.find("nucleus")->select.mode, SelectMode::Centre);
    const std::vector<std::size_t> order = m.selectionOrder();
    EXPECT_LT(std::find(order.begin(), order.end(), 1u), std::find(order.begin(), order.end(), 0u));

    const Manifest label = parseCell(cellManifest("", R"(, "select": {"label": 12})"));
    EXPECT_EQ(label.find("membrane")->select.mode, SelectMode::Label);
    EXPECT_EQ(label.find("membrane")->select.label, 12u);
    // keep_largest stays what it was: false keeps every component.
    const Manifest all = parseCell(cellManifest("", R"(, "process": {"keep_largest": false})"));
    EXPECT_EQ(all.find("membrane")->select.mode, SelectMode::All);
    EXPECT_EQ(all.find("nucleus")->select.mode, SelectMode::Largest);
    // Tubeness is on by default for fibres from a volume, and can be off.
    EXPECT_GT(all.find("mito")->recipe.tubenessUm, 0.0f);
    EXPECT_EQ(all.find("tubes")->recipe.tubenessUm, 0.0f);
    const Manifest off = parseCell(cellManifest("", "", "", R"(, "process": {"tubeness_um": 0})"));
    EXPECT_EQ(off.find("mito")->recipe.tubenessUm, 0.0f);
}

TEST(ManifestTest, CellReferencesAndCyclesAreErrorsThatNameTheLayers) {
    const struct {
        std::string json;
        const char* where;
        const char* why;
    } cases[] = {
        {cellManifest(R"("cell": "cytoplasm",)"), "cell", "names no layer"},
        {cellManifest(R"("cell": "dna",)"), "cell", "surface"},
        {cellManifest(R"("cell": "membrane",)", "", R"(, "within": "mito")"), "layers[1].within",
         "a bound is a surface"},
        {cellManifest("", R"(, "within": "membrane")"), "layers[0].within", "itself"},
        {cellManifest("", "", "", R"(, "within_margin_um": 0.2)"), "layers[2].within_margin_um",
         "no bound"},
        {cellManifest(R"("cell": "membrane",)", "", "", R"(, "within_margin_um": -1)"),
         "layers[2].within_margin_um", "between"},
        {cellManifest("", R"(, "within": "nucleus")", R"(, "within": "membrane")"), "layers",
         "cycle: membrane -> nucleus -> membrane"},
        {cellManifest("", R"(, "select": {"containing": "nucleus"})",
                      R"(, "select": {"containing": "membrane"})"),
         "layers", "select.containing) form a cycle"},
        {cellManifest("", R"(, "select": {"containing": "membrane"})"),
         "layers[0].select.containing", "itself"},
        {cellManifest("", R"(, "select": {"containing": "golgi"})"), "layers[0].select.containing",
         "names no layer"},
        {cellManifest("", R"(, "select": "smallest")"), "layers[0].select", "not a selection"},
        {cellManifest("", R"(, "select": {"label": 0})"), "layers[0].select.label", "between"},
        {cellManifest("", R"(, "select": {"lable": 3})"), "layers[0].select.lable", "unknown key"},
        {cellManifest("", R"(, "select": "centre", "process": {"keep_largest": true})"),
         "layers[0].select", "use one"},
        {cellManifest("", "", "", R"(, "select": "centre")"), "layers[2].select",
         "only surface layers"},
        {cellManifest("", R"(, "seeds": "tubes")"), "layers[0].seeds", "not made from a volume"},
        {cellManifest("", R"(, "seeds": "membrane")"), "layers[0].seeds", "itself"},
        {cellManifest("", R"(, "seeds": "nucleus", "select": {"label": 2})"), "layers[0].seeds",
         "label"},
        {cellManifest("", R"(, "process": {"watershed": "distance"})"),
         "layers[0].process.watershed", "seeds"},
        {cellManifest("", R"(, "seeds": "nucleus", "process": {"watershed": "flood"})"),
         "layers[0].process.watershed", "distance"},
        {cellManifest("", "", "", R"(, "process": {"tubeness_um": 0.001})"),
         "layers[2].process.tubeness_um", "at least"},
        {cellManifest("", "", "", R"(, "process": {"tubeness_min": 2})"),
         "layers[2].process.tubeness_min", "between"},
        {cellManifest("", R"(, "level": 1)"), "layers[0]", "unknown key"},
    };
    for (const auto& c : cases) {
        try {
            (void)parseCell(c.json);
            ADD_FAILURE() << "accepted " << c.json;
        } catch (const DataFileError& error) {
            EXPECT_NE(error.where().find(c.where), std::string::npos) << error.what();
            EXPECT_NE(error.why().find(c.why), std::string::npos) << error.what();
        }
    }
    // A pyramid level belongs to a volume source.
    const Manifest level = parseManifest(
        R"({"name": "x", "layers": [{"name": "a", "kind": "volume", "source": {"volume": "a.ome.zarr", "level": 2}}]})",
        "/data", "test.json");
    EXPECT_EQ(level.layers[0].source.level, 2);
    EXPECT_THROW(
        (void)parseManifest(
            R"({"name": "x", "layers": [{"name": "a", "kind": "volume", "source": {"slices": "s", "level": 1}}]})",
            "/data", "test.json"),
        DataFileError);
}

} // namespace
} // namespace marion
