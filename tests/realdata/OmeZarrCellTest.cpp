// The Allen hiPSC cell 06 (../shared/data/allen-hipsc-cell06/cell06.ome.tif,
// 58 x 5 x 1024 x 1024 uint8, ZCYX) rewritten as OME-Zarr at test time and
// processed through processCell as its OME-TIFF is: Zarr v2 by python3-zarr
// (blosc-lz4 at level 0, a level 1 at half x and y) and Zarr v3 sharded by
// tests/data/zarr/write_zarr.py (zstd). The channels must read back voxel for
// voxel, and the cell's surfaces and fibres must agree with the OME-TIFF's
// (volumes within 0.5 %, lengths within 1 %). About a minute per processing
// on 2 cores, hence a file of its own.

#include "TestSupport.h"
#include "ZarrTestFiles.h"

#include <marion/data/VolumeFile.h>
#include <marion/processing/CellProcessing.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <fstream>
#include <iostream>
#include <numeric>
#include <string>
#include <vector>

namespace marion {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* CELL = "allen-hipsc-cell06/cell06.ome.tif";
constexpr const char* MICROTUBULES = "allen-hipsc-cell06/tub_seg_skeleton.vtk";

double secondsSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// cell06's manifest (../shared/data/allen-hipsc-cell06/cell06.manifest.json)
// with its volume layers read from `volume`.
Manifest cellManifest(const fs::path& volume, const fs::path& microtubules) {
    const json manifest = {{"name", "allen-hipsc-cell06"},
                           {"voxel_size_um", {0.0541, 0.0541, 0.29}},
                           {"layers",
                            {{{"name", "membrane"},
                              {"kind", "surface"},
                              {"source", {{"volume", volume.string()}, {"channel", 0}}}},
                             {{"name", "nucleus"},
                              {"kind", "surface"},
                              {"source", {{"volume", volume.string()}, {"channel", 1}}}},
                             {{"name", "mitochondria"},
                              {"kind", "fibres"},
                              {"source", {{"volume", volume.string()}, {"channel", 2}}}},
                             {{"name", "microtubules"},
                              {"kind", "fibres"},
                              {"source", {{"fibres", microtubules.string()}, {"units", "voxel"}}}},
                             {{"name", "dna"},
                              {"kind", "volume"},
                              {"source", {{"volume", volume.string()}, {"channel", 3}}}}}}};
    return parseManifest(manifest.dump(), volume.parent_path(), "cell06-zarr.json");
}

json summary(const fs::path& volume, const fs::path& microtubules, const char* label) {
    const auto start = std::chrono::steady_clock::now();
    const auto cell = processCell(cellManifest(volume, microtubules));
    std::cout << "[ome-zarr] processCell from " << label << ": " << secondsSince(start) << " s\n";
    return json::parse(summarizeCell(*cell));
}

// The OME-TIFF's summary, processed once for both tests.
const json& tiffSummary(const fs::path& tiff, const fs::path& microtubules) {
    static const json reference = summary(tiff, microtubules, "OME-TIFF");
    return reference;
}

void expectSameCell(const json& ours, const json& reference) {
    ASSERT_EQ(ours["layers"].size(), reference["layers"].size());
    for (std::size_t i = 0; i < ours["layers"].size(); ++i) {
        const json& a = ours["layers"][i];
        const json& b = reference["layers"][i];
        SCOPED_TRACE(b["name"].get<std::string>());
        if (b.contains("volume_um3")) {
            const double expected = b["volume_um3"].get<double>();
            EXPECT_NEAR(a["volume_um3"].get<double>(), expected, 0.005 * std::abs(expected));
        }
        if (b.contains("total_length_um")) {
            const double expected = b["total_length_um"].get<double>();
            EXPECT_NEAR(a["total_length_um"].get<double>(), expected, 0.01 * expected);
        }
        if (b.contains("dims")) {
            EXPECT_EQ(a["dims"], b["dims"]);
            EXPECT_EQ(a["value_range"], b["value_range"]);
        }
    }
}

bool sameVoxels(const Volume& a, const Volume& b) {
    return a.dims() == b.dims() && a.type() == b.type() &&
           a.voxels<std::uint8_t>() == b.voxels<std::uint8_t>();
}

class OmeZarrCellTest : public ::testing::Test {
protected:
    // cell06's five channels as raw bytes (c, z, y, x) for write_zarr.py,
    // and the four the manifest reads, kept to compare with.
    void SetUp() override {
        mTiff = test::sharedData(CELL);
        mMicrotubules = test::sharedData(MICROTUBULES);
        if (mTiff.empty() || mMicrotubules.empty()) {
            GTEST_SKIP() << "shared data " << CELL << " or " << MICROTUBULES
                         << " is absent (../shared/data beside the project); skipping";
        }
        MARION_REQUIRE_ZARR_WRITER();
        const VolumeFileInfo info = inspectVolume(mTiff);
        ASSERT_EQ(info.dims, glm::ivec3(1024, 1024, 58));
        ASSERT_EQ(info.channels, 5);
        std::vector<int> all(5);
        std::iota(all.begin(), all.end(), 0);
        const auto start = std::chrono::steady_clock::now();
        mChannels = readVolumeChannels(mTiff, all);
        std::cout << "[ome-zarr] OME-TIFF, 5 channels: " << secondsSince(start) << " s\n";
        mRaw = mScratch.path() / "cell06.raw";
        std::ofstream out(mRaw, std::ios::binary);
        for (const Volume& channel : mChannels) {
            channel.voxels<std::uint8_t>().forEachBlock(
                [&](std::span<const std::uint8_t> block, std::size_t) {
                    out.write(reinterpret_cast<const char*>(block.data()),
                              static_cast<std::streamsize>(block.size()));
                });
        }
        ASSERT_TRUE(out.good());
    }

    fs::path write(const std::string& name, json config) {
        config["shape"] = {5, 58, 1024, 1024};
        config["axes"] = "czyx";
        config["raw"] = mRaw.string();
        config["scale"] = {1.0, 0.29, 0.0541, 0.0541};
        const auto start = std::chrono::steady_clock::now();
        const fs::path path = test::writeZarr(mScratch.path() / name, config);
        std::cout << "[ome-zarr] wrote " << name << ": " << secondsSince(start) << " s\n";
        return path;
    }

    // Reads back every channel the manifest uses, voxel for voxel.
    void expectChannels(const fs::path& zarr, const char* label) {
        const std::vector<int> used{0, 1, 2, 3};
        const auto start = std::chrono::steady_clock::now();
        const std::vector<Volume> read = readVolumeChannels(zarr, used);
        std::cout << "[ome-zarr] " << label << ", 4 channels: " << secondsSince(start) << " s\n";
        ASSERT_EQ(read.size(), used.size());
        for (std::size_t i = 0; i < used.size(); ++i) {
            EXPECT_TRUE(sameVoxels(read[i], mChannels[static_cast<std::size_t>(used[i])]))
                << "channel " << used[i];
            EXPECT_NEAR(read[i].voxelSizeUm().x, 0.0541f, 1e-6f);
            EXPECT_NEAR(read[i].voxelSizeUm().z, 0.29f, 1e-6f);
        }
    }

    test::ScratchDir mScratch;
    fs::path mTiff;
    fs::path mMicrotubules;
    fs::path mRaw;
    std::vector<Volume> mChannels;
};

TEST_F(OmeZarrCellTest, ZarrV2BloscPyramidProcessesLikeTheOmeTiff) {
    const fs::path zarr = write("cell06.ome.zarr", {{"format", 2},
                                                    {"compressor", "blosc-lz4"},
                                                    {"clevel", 0},
                                                    {"chunks", {1, 16, 256, 256}},
                                                    {"levels", 2}});
    const VolumeFileInfo info = inspectVolume(zarr);
    EXPECT_EQ(info.levels, 2);
    EXPECT_EQ(info.level, 0);
    const VolumeFileInfo half = inspectVolume(zarr, VolumeReadOptions{1});
    EXPECT_EQ(half.dims, glm::ivec3(512, 512, 58));
    expectChannels(zarr, "OME-Zarr v2 blosc-lz4 level 0");
    expectSameCell(summary(zarr, mMicrotubules, "OME-Zarr v2"), tiffSummary(mTiff, mMicrotubules));
}

TEST_F(OmeZarrCellTest, ZarrV3ShardedZstdProcessesLikeTheOmeTiff) {
    const fs::path zarr = write("cell06-v3.ome.zarr", {{"format", 3},
                                                       {"compressor", "zstd"},
                                                       {"chunks", {1, 16, 256, 256}},
                                                       {"shards", {1, 64, 512, 512}}});
    expectChannels(zarr, "OME-Zarr v3 sharded zstd");
    expectSameCell(summary(zarr, mMicrotubules, "OME-Zarr v3"), tiffSummary(mTiff, mMicrotubules));
}

} // namespace
} // namespace marion
