// Loading scene plugins (pipeline/scene/ScenePlugin.h): private copies that
// live exactly as long as something of the plugin does, the original free to
// be rebuilt meanwhile, and a clear refusal of every file that is not a scene
// of this ABI, with nothing left loaded or copied.

#include <marion/core/FileIo.h>
#include <marion/scene/ScenePlugin.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace marion;

namespace {

const fs::path SCENES = MARION_TEST_SCENE_DIR;
const fs::path PLUGINS = MARION_TEST_PLUGIN_DIR;

class ScenePluginTest : public ::testing::Test {
protected:
    void SetUp() override {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        mRoot = fs::temp_directory_path() /
                ("marion-plugin-test-" + std::to_string(getpid()) + "-" + info->name());
        fs::remove_all(mRoot);
        fs::create_directories(mRoot);
    }
    void TearDown() override { fs::remove_all(mRoot); }

    [[nodiscard]] fs::path copies() const { return mRoot / "copies"; }
    [[nodiscard]] std::size_t copyCount() const {
        std::error_code ignored;
        if (!fs::exists(copies(), ignored)) {
            return 0;
        }
        return static_cast<std::size_t>(std::distance(fs::directory_iterator(copies()), {}));
    }
    // Whether the dynamic loader still maps `file`.
    [[nodiscard]] static bool mapped(const fs::path& file) {
        std::ifstream maps("/proc/self/maps");
        std::string line;
        while (std::getline(maps, line)) {
            if (line.find(file.string()) != std::string::npos) {
                return true;
            }
        }
        return false;
    }
    // The message load() refuses `file` with; fails the test when it loads.
    [[nodiscard]] std::string refusal(const fs::path& file) const {
        try {
            (void)ScenePlugin::load(file, copies());
        } catch (const ScenePluginError& error) {
            return error.what();
        }
        ADD_FAILURE() << file << " loaded";
        return {};
    }

    fs::path mRoot;
};

// The layers the cell's render scene declares parameters for.
CellData twoLayers() {
    CellData cell;
    cell.name = "test";
    cell.layers.push_back({"membrane", LayerKind::Surface, {}, {}, {}, {}});
    cell.layers.push_back({"mitochondria", LayerKind::Fibres, {}, {}, {}, {}});
    return cell;
}

glm::vec3 defaultBackground(const RenderScene& scene) {
    const auto schema = scene.schema(twoLayers());
    const ParameterSpec* spec = schema->find("effects.background");
    EXPECT_NE(spec, nullptr);
    return spec != nullptr ? std::get<glm::vec3>(spec->defaultValue) : glm::vec3(-1.0f);
}

} // namespace

TEST_F(ScenePluginTest, LoadsAPrivateCopyThatGoesWithTheLastObjectOfThePlugin) {
    std::shared_ptr<const ScenePlugin> plugin =
        ScenePlugin::load(SCENES / "marion-cell-render.so", copies());
    EXPECT_EQ(plugin->kind(), SceneKind::Render);
    EXPECT_EQ(plugin->name(), "cell");
    EXPECT_EQ(plugin->file(), SCENES / "marion-cell-render.so");
    EXPECT_NE(plugin->copy(), plugin->file());
    EXPECT_EQ(plugin->copy().parent_path(), copies());
    EXPECT_EQ(plugin->contentHash().size(), 16u);
    const fs::path copy = plugin->copy();
    EXPECT_TRUE(fs::exists(copy));
    EXPECT_TRUE(mapped(copy));

    // The schema outlives the plugin handle and the scene: it keeps the copy.
    std::shared_ptr<const RenderScene> scene = plugin->renderScene();
    std::shared_ptr<const ParameterSchema> schema = scene->schema(twoLayers());
    ASSERT_NE(schema, nullptr);
    EXPECT_NE(schema->find("membrane.fresnel"), nullptr);
    EXPECT_NE(schema->find("mitochondria.blur_radius"), nullptr);
    plugin.reset();
    scene.reset();
    EXPECT_TRUE(fs::exists(copy));
    EXPECT_NE(schema->find("effects.fog"), nullptr);
    ParameterSet parameters(schema);
    parameters.set("effects.fog", 0.5);
    EXPECT_EQ(parameters.number("effects.fog"), 0.5);

    // The last object gone: unloaded and deleted.
    parameters = ParameterSet(std::make_shared<ParameterSchema>());
    schema.reset();
    EXPECT_FALSE(fs::exists(copy));
    EXPECT_FALSE(mapped(copy)) << "the old version stays mapped after its last object went";
    EXPECT_EQ(copyCount(), 0u);
}

TEST_F(ScenePluginTest, TheOriginalCanBeRebuiltWhileItsCopyServesAndBothVersionsRunSideBySide) {
    const fs::path file = mRoot / "render.so";
    fs::copy_file(SCENES / "marion-cell-render.so", file);
    const auto first = ScenePlugin::load(file, copies());
    // The "rebuild": new bytes in place, as a linker writes them.
    const std::vector<std::uint8_t> variant =
        readFileBytes(PLUGINS / "marion-cell-render-variant.so");
    {
        std::ofstream out(file, std::ios::binary | std::ios::trunc);
        out.write(reinterpret_cast<const char*>(variant.data()),
                  static_cast<std::streamsize>(variant.size()));
    }
    const auto second = ScenePlugin::load(file, copies());
    EXPECT_NE(first->copy(), second->copy());
    EXPECT_NE(first->contentHash(), second->contentHash());
    EXPECT_EQ(copyCount(), 2u);

    // Each copy runs its own code: the variant's background is light.
    const glm::vec3 dark = defaultBackground(*first->renderScene());
    const glm::vec3 light = defaultBackground(*second->renderScene());
    EXPECT_LT(dark.r + dark.g + dark.b, 0.5f);
    EXPECT_GT(light.r + light.g + light.b, 2.0f);
    EXPECT_NE(first->description(), second->description());
}

TEST_F(ScenePluginTest, TheDataSceneGivesTheBuiltinCellsLayersWithoutProcessing) {
    const auto plugin = ScenePlugin::load(SCENES / "marion-cell-data.so", copies());
    EXPECT_EQ(plugin->kind(), SceneKind::Data);
    const auto layers = plugin->dataScene()->layers({{}, {}, 7});
    ASSERT_FALSE(layers->layers.empty());
    EXPECT_EQ(layers->version, 7u);
    EXPECT_EQ(layers->layers.front().name, "membrane");
    for (const CellLayer& layer : layers->layers) {
        EXPECT_FALSE(layer.mesh || layer.fibres || layer.volume) << layer.name;
    }
    // A manifest that is not there is the data scene's error, not a crash.
    EXPECT_THROW((void)plugin->dataScene()->layers({mRoot / "missing.json", {}, 1}), Error);
}

TEST_F(ScenePluginTest, AskingAPluginForTheOtherKindIsRefused) {
    const auto data = ScenePlugin::load(SCENES / "marion-cell-data.so", copies());
    const auto render = ScenePlugin::load(SCENES / "marion-cell-render.so", copies());
    EXPECT_THROW((void)data->renderScene(), ScenePluginError);
    EXPECT_THROW((void)render->dataScene(), ScenePluginError);
}

TEST_F(ScenePluginTest, EveryFileThatIsNotASceneOfThisAbiIsRefusedWithItsReason) {
    const fs::path missing = mRoot / "missing.so";
    EXPECT_NE(refusal(missing).find("missing.so: no such file"), std::string::npos);
    EXPECT_NE(refusal(mRoot).find("is not a regular file"), std::string::npos);

    // Random bytes, as a build interrupted half-way might leave.
    const fs::path corrupt = mRoot / "corrupt.so";
    {
        std::mt19937 random(7);
        std::ofstream out(corrupt, std::ios::binary);
        for (int i = 0; i < 4096; ++i) {
            out.put(static_cast<char>(random() & 0xffu));
        }
    }
    const std::string garbage = refusal(corrupt);
    EXPECT_NE(garbage.find(corrupt.string()), std::string::npos) << garbage;
    EXPECT_NE(garbage.find("cannot be loaded"), std::string::npos) << garbage;

    const std::string noEntry = refusal(PLUGINS / "marion-test-no-entry-scene.so");
    EXPECT_NE(noEntry.find("no marion_scene_module() entry point"), std::string::npos) << noEntry;

    const std::string abi = refusal(PLUGINS / "marion-test-wrong-abi-scene.so");
    EXPECT_NE(abi.find("scene ABI version " + std::to_string(MARION_SCENE_ABI_VERSION + 1u)),
              std::string::npos)
        << abi;
    EXPECT_NE(abi.find("this host loads version " + std::to_string(MARION_SCENE_ABI_VERSION)),
              std::string::npos)
        << abi;

    const std::string throws = refusal(PLUGINS / "marion-test-throwing-scene.so");
    EXPECT_NE(throws.find("failed to initialise: this test scene refuses to start"),
              std::string::npos)
        << throws;

    // Nothing of them stays: no copy left behind.
    EXPECT_EQ(copyCount(), 0u);
}

TEST_F(ScenePluginTest, APluginLoadedInPlaceIsNeitherCopiedNorDeleted) {
    const fs::path file = mRoot / "render.so";
    fs::copy_file(SCENES / "marion-cell-render.so", file);
    {
        const auto plugin = ScenePlugin::load(file);
        EXPECT_EQ(plugin->copy(), file);
    }
    EXPECT_TRUE(fs::exists(file));
    EXPECT_EQ(copyCount(), 0u);
}
