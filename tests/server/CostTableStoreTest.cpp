#include "CostTableStore.h"

#include <gtest/gtest.h>

#include <fstream>
#include <unistd.h>

namespace marion::server {
namespace {

namespace fs = std::filesystem;

class CostTableStoreTest : public ::testing::Test {
protected:
    void SetUp() override {
        mFolder = fs::temp_directory_path() / ("marion-costs-" + std::to_string(getpid()));
        fs::remove_all(mFolder);
        mCell.name = "cell";
        mCell.layers = {{.name = "membrane", .key = "m1"}, {.name = "nucleus", .key = "n1"}};
        mPlan.layers = {"membrane", "nucleus"};
        mPlan.workers = 1;
    }
    void TearDown() override { fs::remove_all(mFolder); }

    [[nodiscard]] CostTableStore store(const std::string& device = "llvmpipe") const {
        return CostTableStore(mFolder, mCell, "scene-1", mPlan, {device});
    }
    [[nodiscard]] balancer::CostTable table() const {
        balancer::CostTable made(mPlan.layers, 1, 160.0 * 90.0);
        made.setEntry(0, 3, {12.5, 0.5, 4});
        return made;
    }

    fs::path mFolder;
    CellData mCell;
    balancer::SamplingPlan mPlan;
};

TEST_F(CostTableStoreTest, ATableSavedIsReadBackByTheSameIdentityOnly) {
    EXPECT_FALSE(store().read(mPlan.layers)) << "nothing saved yet";
    store().save(table());
    const std::optional<balancer::CostTable> back = store().read(mPlan.layers);
    ASSERT_TRUE(back);
    ASSERT_TRUE(back->entry(0, 3));
    EXPECT_DOUBLE_EQ(back->entry(0, 3)->meanMs, 12.5);
    // Another device, dataset version or scene: another file.
    EXPECT_NE(store("NVIDIA H100").file(), store().file());
    EXPECT_FALSE(store("NVIDIA H100").read(mPlan.layers));
    mCell.layers[1].key = "n2";
    EXPECT_FALSE(store().read(mPlan.layers)) << "a layer's data changed";
}

TEST_F(CostTableStoreTest, ATableThatDoesNotFitOrIsCorruptIsSampledAgain) {
    store().save(table());
    EXPECT_FALSE(store().read({"membrane", "mitochondria"})) << "other layers";
    std::ofstream(store().file(), std::ios::trunc) << "{\"not\": \"a cost table\"";
    EXPECT_FALSE(store().read(mPlan.layers)) << "truncated JSON";
}

TEST_F(CostTableStoreTest, TheMasksAloneAreReadBackUntilTheSettingsAreTimed) {
    // Saved when the masks are timed, before the settings are (a restart
    // then times only the settings); another count of settings does not fit.
    mPlan.settings = {{.name = "effects.ambient_occlusion", .baseline = 0.0, .samples = {1.0}},
                      {.name = "volume.steps", .baseline = 64.0, .samples = {256.0}}};
    store().save(table());
    const std::optional<balancer::CostTable> masks = store().read(mPlan.layers);
    ASSERT_TRUE(masks);
    EXPECT_TRUE(masks->settings().empty());
    store().save(table().withSettings(mPlan.settings));
    const std::optional<balancer::CostTable> full = store().read(mPlan.layers);
    ASSERT_TRUE(full);
    EXPECT_EQ(full->settings().size(), 2U);
    store().save(table().withSettings({mPlan.settings.front()}));
    EXPECT_FALSE(store().read(mPlan.layers)) << "one setting of two";
}

TEST_F(CostTableStoreTest, NoFolderPersistsNothing) {
    const CostTableStore none({}, mCell, "scene-1", mPlan, {"llvmpipe"});
    EXPECT_TRUE(none.file().empty());
    none.save(table());
    EXPECT_FALSE(none.read(mPlan.layers));
    EXPECT_FALSE(fs::exists(mFolder));
}

TEST_F(CostTableStoreTest, AnUnwritableFolderIsLoggedNotThrown) {
    fs::create_directories(mFolder.parent_path());
    std::ofstream(mFolder) << "a file where the folder should be";
    EXPECT_NO_THROW(store().save(table()));
    fs::remove(mFolder);
}

} // namespace
} // namespace marion::server
