#include "TestSupport.h"

#include <marion/codec/ImageCodec.h>
#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/data/BuiltinCell.h>
#include <marion/data/FibreFile.h>
#include <marion/data/MeshFile.h>
#include <marion/processing/CellProcessing.h>
#include <marion/processing/LiveCell.h>
#include <marion/processing/MeshMeasures.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <fstream>
#include <mutex>
#include <set>
#include <thread>

namespace marion {
namespace {

// A ball of `radius` µm as a folder of 8-bit PNG slices (0/255), 0.1 µm voxels.
void writeBallSlices(const std::filesystem::path& folder, double radius, int size = 48) {
    std::filesystem::create_directories(folder);
    for (int z = 0; z < size; ++z) {
        Image slice(size, size, PixelFormat::Gray8);
        for (int y = 0; y < size; ++y) {
            for (int x = 0; x < size; ++x) {
                const double d = std::hypot(x - size / 2.0, y - size / 2.0, z - size / 2.0) * 0.1;
                slice.pixel(x, y)[0] = d <= radius ? 255 : 0;
            }
        }
        writeImageFile(folder / ("slice_" + std::to_string(z) + ".png"), slice.view());
    }
}

void writeText(const std::filesystem::path& file, const std::string& text) {
    std::ofstream(file, std::ios::binary) << text;
}

std::string manifestJson(const std::string& fibresFile = "tubes.txt") {
    return R"({
      "name": "test-cell",
      "voxel_size_um": [0.1, 0.1, 0.1],
      "layers": [
        {"name": "ball", "kind": "surface", "source": {"slices": "ball"},
         "process": {"smoothing_um": 0.15, "target_triangles": 2000, "surface_smoothing_iterations": 4}},
        {"name": "tubes", "kind": "fibres", "source": {"fibres": ")" +
           fibresFile + R"("},
         "process": {"upsample_um": 0.05, "fibre_smoothing_um": 0.1}},
        {"name": "raw", "kind": "volume", "source": {"slices": "ball"}}
      ]
    })";
}

class CellProcessingTest : public ::testing::Test {
protected:
    void SetUp() override {
        writeBallSlices(scratch.path() / "ball", 1.5);
        writeText(scratch.path() / "tubes.txt", "0 0 0\n1 0 0\n2 0.5 0\n\n0 1 0\n0 2 0\n");
        writeText(scratch.path() / "cell.json", manifestJson());
    }
    test::ScratchDir scratch;
};

TEST_F(CellProcessingTest, EveryLayerIsBuiltFromItsSourceAndRecipe) {
    const Manifest manifest = readManifest(scratch.path() / "cell.json");
    CellReport report;
    const auto cell = processCell(manifest, nullptr, &report);
    ASSERT_EQ(cell->layers.size(), 3u);

    const CellLayer& ball = cell->layers[0];
    ASSERT_TRUE(ball.mesh);
    const MeshMeasures measures = measureMesh(*ball.mesh);
    EXPECT_TRUE(measures.watertight);
    EXPECT_LE(ball.mesh->triangleCount(), 2000u) << "simplified to the target";
    const double expectedVolume = 4.0 / 3.0 * M_PI * std::pow(1.5, 3);
    EXPECT_NEAR(measures.volumeUm3, expectedVolume, 0.1 * expectedVolume);

    const CellLayer& tubes = cell->layers[1];
    ASSERT_TRUE(tubes.fibres);
    EXPECT_EQ(tubes.fibres->fibreCount(), 2u);
    EXPECT_GT(tubes.fibres->vertexCount(), 40u) << "up-sampled at 0.05 µm";
    EXPECT_EQ(tubes.fibres->fibrePoints(0).front(), glm::vec3(0.0f)) << "endpoints stay";

    const CellLayer& raw = cell->layers[2];
    ASSERT_TRUE(raw.volume);
    EXPECT_EQ(raw.volume->dims(), glm::ivec3(48, 48, 48));
    EXPECT_EQ(raw.volume->voxelSizeUm(), glm::vec3(0.1f)) << "the manifest's voxel size wins";
    for (const LayerReport& layer : report.layers) {
        EXPECT_FALSE(layer.fromCache);
        EXPECT_FALSE(layer.name.empty());
    }
    for (const CellLayer& layer : cell->layers) {
        EXPECT_EQ(layer.key.size(), 32u);
    }
}

TEST_F(CellProcessingTest, SummaryHasTheFiguresABiologistChecks) {
    const auto cell = processCell(readManifest(scratch.path() / "cell.json"));
    const auto summary = nlohmann::json::parse(summarizeCell(*cell));
    ASSERT_EQ(summary["layers"].size(), 3u);
    const auto& ball = summary["layers"][0];
    EXPECT_EQ(ball["name"], "ball");
    EXPECT_EQ(ball["kind"], "surface");
    for (const char* key : {"vertices", "triangles", "area_um2", "volume_um3"}) {
        EXPECT_TRUE(ball.contains(key)) << key;
    }
    EXPECT_NEAR(ball["area_um2"].get<double>(), 4.0 * M_PI * 1.5 * 1.5, 0.12 * 4.0 * M_PI * 2.25);
    const auto& tubes = summary["layers"][1];
    EXPECT_EQ(tubes["fibres"], 2);
    EXPECT_NEAR(tubes["total_length_um"].get<double>(), 1.0 + std::hypot(1.0, 0.5) + 1.0, 0.05);
    const auto& raw = summary["layers"][2];
    EXPECT_EQ(raw["dims"], nlohmann::json({48, 48, 48}));
    EXPECT_EQ(raw["value_range"], nlohmann::json({0.0, 255.0}));
}

TEST_F(CellProcessingTest, TheCacheServesUnchangedLayersAndRebuildsChangedOnes) {
    const ProcessedCache cache(scratch.path() / "cache");
    const Manifest manifest = readManifest(scratch.path() / "cell.json");
    const auto first = processCell(manifest, &cache);
    CellReport report;
    const auto second = processCell(manifest, &cache, &report);
    for (const LayerReport& layer : report.layers) {
        EXPECT_TRUE(layer.fromCache) << layer.name;
    }
    EXPECT_EQ(second->layers[0].mesh->triangleCount(), first->layers[0].mesh->triangleCount());
    EXPECT_TRUE(second->layers[1].fibres->points() == first->layers[1].fibres->points());
    EXPECT_EQ(second->layers[0].name, "ball");

    writeText(scratch.path() / "tubes.txt", "0 0 0\n3 0 0\n");
    (void)processCell(manifest, &cache, &report);
    EXPECT_TRUE(report.layers[0].fromCache);
    EXPECT_FALSE(report.layers[1].fromCache) << "the changed file is processed again";
    EXPECT_TRUE(report.layers[2].fromCache);

    // A corrupt entry is detected, rebuilt, and served from the cache again.
    const auto entry = cache.entryPath(second->layers[0].key);
    std::vector<std::uint8_t> bytes = readFileBytes(entry);
    bytes[bytes.size() - 5] ^= 0x10;
    writeFileAtomically(entry, bytes);
    const auto rebuilt = processCell(manifest, &cache, &report);
    EXPECT_FALSE(report.layers[0].fromCache);
    EXPECT_EQ(rebuilt->layers[0].mesh->triangleCount(), first->layers[0].mesh->triangleCount());
    (void)processCell(manifest, &cache, &report);
    EXPECT_TRUE(report.layers[0].fromCache) << "the rebuilt entry is stored";
}

TEST_F(CellProcessingTest, ARecipeChangeChangesTheKey) {
    const Manifest a = readManifest(scratch.path() / "cell.json");
    Manifest b = a;
    b.layers[0].recipe.isoValue = 0.45f;
    EXPECT_NE(layerKey(a, a.layers[0]), layerKey(b, b.layers[0]));
    EXPECT_EQ(layerKey(a, a.layers[1]), layerKey(b, b.layers[1]));
    Manifest c = a;
    c.voxelSizeUm = glm::vec3(0.2f);
    EXPECT_NE(layerKey(a, a.layers[2]), layerKey(c, c.layers[2])) << "the voxel size is an input";
}

TEST_F(CellProcessingTest, FailuresNameTheLayerAndTheFile) {
    writeText(scratch.path() / "broken.json", manifestJson("missing.txt"));
    try {
        (void)processCell(readManifest(scratch.path() / "broken.json"));
        ADD_FAILURE() << "processed a missing file";
    } catch (const LayerProcessingError& error) {
        EXPECT_EQ(error.layer(), "tubes");
        EXPECT_NE(std::string(error.what()).find("missing.txt"), std::string::npos) << error.what();
    }
    writeText(scratch.path() / "nan.txt", "0 0 0\nnan 1 0\n");
    writeText(scratch.path() / "nan.json", manifestJson("nan.txt"));
    EXPECT_THROW((void)processCell(readManifest(scratch.path() / "nan.json")), LayerProcessingError)
        << "NaN in an input file is rejected";
}

TEST_F(CellProcessingTest, AnEmptyMaskGivesAnEmptySurfaceNotAFailure) {
    std::filesystem::remove_all(scratch.path() / "ball");
    writeBallSlices(scratch.path() / "ball", 0.0001,
                    16); // only the centre voxel, then thresholded away
    const Manifest manifest = parseManifest(
        R"({"name": "e", "layers": [{"name": "none", "kind": "surface", "source": {"slices": "ball"},
            "process": {"threshold": 255}}]})",
        scratch.path(), "e.json");
    const auto cell = processCell(manifest);
    ASSERT_TRUE(cell->layers[0].mesh);
    EXPECT_EQ(cell->layers[0].mesh->triangleCount(), 0u);
}

TEST(BuiltinCellProcessingTest, TheBuiltinCellRunsTheRealProcessingPath) {
    const BuiltinCell builtin = makeBuiltinCell({.sizeScale = 0.45f});
    const auto cell = processCell(builtin.manifest);
    const CellLayer* membrane = cell->find("membrane");
    const CellLayer* nucleus = cell->find("nucleus");
    const CellLayer* mitochondria = cell->find("mitochondria");
    const CellLayer* microtubules = cell->find("microtubules");
    ASSERT_TRUE(membrane && nucleus && mitochondria && microtubules && cell->find("dna"));
    EXPECT_TRUE(measureMesh(*membrane->mesh).watertight);
    EXPECT_TRUE(measureMesh(*nucleus->mesh).watertight);
    EXPECT_GT(measureMesh(*membrane->mesh).volumeUm3, measureMesh(*nucleus->mesh).volumeUm3 * 2.0);
    // The nucleus lies inside the membrane.
    const Bounds cellBox = membrane->mesh->bounds();
    const Bounds nucleusBox = nucleus->mesh->bounds();
    for (int axis = 0; axis < 3; ++axis) {
        EXPECT_LT(cellBox.min[axis], nucleusBox.min[axis]);
        EXPECT_GT(cellBox.max[axis], nucleusBox.max[axis]);
    }
    EXPECT_GT(mitochondria->fibres->fibreCount(),
              static_cast<std::size_t>(builtin.geometry.mitochondria) / 2);
    EXPECT_GT(microtubules->fibres->fibreCount(), 10u);
    // Most microtubules start or end near the centrosome.
    int nearCentrosome = 0;
    for (std::size_t f = 0; f < microtubules->fibres->fibreCount(); ++f) {
        const auto points = microtubules->fibres->fibrePoints(f);
        const float d = std::min(glm::length(points.front() - builtin.geometry.centrosomeUm),
                                 glm::length(points.back() - builtin.geometry.centrosomeUm));
        nearCentrosome += d < 2.0f ? 1 : 0;
    }
    EXPECT_GT(nearCentrosome, 5);
}

TEST_F(CellProcessingTest, LiveCellSwapsWholeVersionsAndKeepsTheOldOnBadData) {
    LiveCell live(scratch.path() / "cell.json", {.cacheDirectory = scratch.path() / "cache"});
    const auto v1 = live.current();
    EXPECT_EQ(v1->version, 1u);
    EXPECT_FALSE(live.refresh()) << "nothing changed";
    std::vector<std::uint64_t> seen;
    live.onUpdate(
        [&seen](const std::shared_ptr<const CellData>& data) { seen.push_back(data->version); });

    // File times have a resolution; make the change visible by size as well.
    writeText(scratch.path() / "tubes.txt", "0 0 0\n5 0 0\n\n1 1 1\n1 2 1\n\n2 2 2\n2 3 2\n");
    ASSERT_TRUE(live.refresh());
    const auto v2 = live.current();
    EXPECT_EQ(v2->version, 2u);
    EXPECT_EQ(v2->find("tubes")->fibres->fibreCount(), 3u);
    EXPECT_EQ(v1->find("tubes")->fibres->fibreCount(), 2u) << "a held snapshot never changes";
    EXPECT_EQ(v2->find("ball")->mesh, v2->find("ball")->mesh);
    EXPECT_EQ(seen, std::vector<std::uint64_t>{2});

    writeText(scratch.path() / "tubes.txt", "0 0 0\ninf 0 0 this is not a fibre file at all\n");
    EXPECT_FALSE(live.refresh());
    ASSERT_TRUE(live.lastError());
    EXPECT_NE(live.lastError()->find("tubes"), std::string::npos) << *live.lastError();
    EXPECT_EQ(live.current(), v2) << "bad data keeps the old version";
    EXPECT_FALSE(live.refresh()) << "the same bad file is not retried";

    writeText(scratch.path() / "tubes.txt", "0 0 0\n1 0 0\n");
    EXPECT_TRUE(live.refresh());
    EXPECT_EQ(live.current()->version, 3u);
    EXPECT_FALSE(live.lastError());
}

TEST_F(CellProcessingTest, LiveCellWatcherPicksUpChangesInTheBackground) {
    LiveCell live(scratch.path() / "cell.json",
                  {.cacheDirectory = {}, .pollInterval = std::chrono::milliseconds(20)});
    live.startWatching();
    writeText(scratch.path() / "tubes.txt", "0 0 0\n2 0 0\n2 2 0\n2 2 2\n");
    for (int i = 0; i < 500 && live.current()->version == 1; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    EXPECT_EQ(live.current()->version, 2u);
    EXPECT_EQ(live.current()->find("tubes")->fibres->fibreCount(), 1u);
}

TEST_F(CellProcessingTest, LiveCellTakesTheHostsProcessingAndVersions) {
    // A host with its own data scene and its own version counter (the
    // server's operator reloads number versions too).
    std::uint64_t hostVersion = 10;
    std::vector<std::uint64_t> suggested;
    LiveCellOptions options;
    options.process = [&](const std::filesystem::path& manifest, std::uint64_t version) {
        suggested.push_back(version);
        std::shared_ptr<CellData> cell = processCell(readManifest(manifest));
        cell->version = hostVersion++;
        return std::shared_ptr<const CellData>(std::move(cell));
    };
    LiveCell live(scratch.path() / "cell.json", std::move(options));
    EXPECT_EQ(live.current()->version, 10u) << "the host's stamp is kept";
    std::vector<std::string> errors;
    live.onError([&errors](const std::string& why) { errors.push_back(why); });

    writeText(scratch.path() / "tubes.txt", "0 0 0\n5 0 0\n\n1 1 1\n1 2 1\n\n2 2 2\n2 3 2\n");
    ASSERT_TRUE(live.refresh());
    EXPECT_EQ(live.current()->version, 11u);
    EXPECT_EQ(live.current()->find("tubes")->fibres->fibreCount(), 3u);
    EXPECT_EQ(live.updates(), 1u);

    // A host stamp that does not go up is replaced by the next version.
    hostVersion = 3;
    writeText(scratch.path() / "tubes.txt", "0 0 0\n1 0 0\n");
    ASSERT_TRUE(live.refresh());
    EXPECT_EQ(live.current()->version, 12u);
    EXPECT_EQ(suggested, (std::vector<std::uint64_t>{1, 11, 12}));

    // A manifest that does not parse never reaches the host.
    writeText(scratch.path() / "cell.json", "{\"name\": ");
    EXPECT_FALSE(live.refresh());
    EXPECT_EQ(suggested.size(), 3u);
    ASSERT_EQ(errors.size(), 1u);
    EXPECT_NE(errors[0].find("cell.json"), std::string::npos) << errors[0];
    EXPECT_EQ(live.failures(), 1u);
    EXPECT_EQ(live.current()->version, 12u);
}

TEST_F(CellProcessingTest, LiveCellWaitsForAReprocessingUnderWayWhenDestroyed) {
    std::mutex mutex;
    std::condition_variable entered;
    bool inside = false;
    std::atomic<bool> finished{false};
    LiveCellOptions options;
    options.pollInterval = std::chrono::milliseconds(20);
    options.process = [&](const std::filesystem::path& manifest, std::uint64_t version) {
        std::shared_ptr<CellData> cell = processCell(readManifest(manifest));
        cell->version = version;
        if (version > 1) {
            {
                const std::lock_guard lock(mutex);
                inside = true;
            }
            entered.notify_all();
            // A slow re-processing: the destructor must wait for it.
            std::this_thread::sleep_for(std::chrono::milliseconds(200));
            finished.store(true);
        }
        return std::shared_ptr<const CellData>(std::move(cell));
    };
    {
        LiveCell live(scratch.path() / "cell.json", std::move(options));
        live.startWatching();
        writeText(scratch.path() / "tubes.txt", "0 0 0\n2 0 0\n");
        std::unique_lock lock(mutex);
        ASSERT_TRUE(entered.wait_for(lock, std::chrono::seconds(10), [&] { return inside; }));
        lock.unlock();
        live.stopWatching(); // returns at once; the destructor joins
    }
    EXPECT_TRUE(finished.load());
}

} // namespace
} // namespace marion

namespace marion {
namespace {

TEST(BuiltinCellProcessingTest, MitochondriaAreAtThePapersScale) {
    // Mindek et al. render about 65 000 mitochondria centre-line vertices
    // after up-sampling; the full-size built-in cell is tuned to that load.
    const auto cell = processCell(makeBuiltinCell().manifest);
    const FibreSet& mitochondria = *cell->find("mitochondria")->fibres;
    EXPECT_GT(mitochondria.vertexCount(), 55'000u);
    EXPECT_LT(mitochondria.vertexCount(), 75'000u);
    const auto ids = [&] {
        std::set<std::uint32_t> unique;
        for (const FibreRange& fibre : mitochondria.fibres()) {
            unique.insert(fibre.id);
        }
        return unique.size();
    }();
    EXPECT_GT(ids, 200u) << "a few hundred separate organelles";
    EXPECT_LT(ids, 800u);
    const Bounds box = cell->find("membrane")->mesh->bounds();
    EXPECT_NEAR(box.max.x - box.min.x, 20.0f, 4.0f) << "about 20 µm across";
}

} // namespace
} // namespace marion
