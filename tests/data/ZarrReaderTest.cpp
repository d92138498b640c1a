// OME-Zarr volumes (ZarrReader.cpp through VolumeFile.h): every image is
// written at run time by tests/data/zarr/write_zarr.py (ZarrTestFiles.h) with
// the test pattern v = x + 3y + 7z + 50c + 13t, so each test states the file it
// reads; corrupt cases edit those files.

#include "TestSupport.h"
#include "ZarrTestFiles.h"

#include <marion/core/Error.h>
#include <marion/data/VolumeFile.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace marion {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using test::ScratchDir;
using test::writeZarr;

bool contains(const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos;
}

// The test pattern stored as `dtype` and read back as a float.
float patternValue(const std::string& dtype, int x, int y, int z, int c) {
    const long v = x + 3L * y + 7L * z + 50L * c;
    if (dtype == "uint8") {
        return static_cast<float>(v % 256);
    }
    if (dtype == "uint16") {
        return static_cast<float>(v + 1000);
    }
    if (dtype == "int8") {
        return static_cast<float>(v % 200 - 100);
    }
    if (dtype == "int16") {
        return static_cast<float>(3 * v - 1000);
    }
    return static_cast<float>(static_cast<double>(v) / 2.0 - 3.25);
}

// Every voxel of `volume` is the pattern of channel `c` at `level` (y and x
// subsampled by 2^level), except those `fill` says are fill values.
void expectPattern(
    const Volume& volume, const std::string& dtype, int c, int level = 0,
    const std::function<bool(int, int, int)>& isFill = [](int, int, int) { return false; },
    float fillValue = 0.0f) {
    const glm::ivec3 dims = volume.dims();
    const int step = 1 << level;
    for (int z = 0; z < dims.z; ++z) {
        for (int y = 0; y < dims.y; ++y) {
            for (int x = 0; x < dims.x; ++x) {
                const float expected =
                    isFill(x, y, z) ? fillValue : patternValue(dtype, x * step, y * step, z, c);
                ASSERT_EQ(volume.valueAt(x, y, z), expected)
                    << "voxel (" << x << ", " << y << ", " << z << ") of channel " << c;
            }
        }
    }
}

// what() of the DataFileError `read` throws; fails the test when it throws
// something else or nothing.
template <class F> std::string dataFileError(F&& read) {
    try {
        read();
    } catch (const DataFileError& error) {
        return error.what();
    } catch (const std::exception& error) {
        ADD_FAILURE() << "not a DataFileError: " << error.what();
        return {};
    }
    ADD_FAILURE() << "no DataFileError";
    return {};
}

std::string readBytes(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void writeBytes(const fs::path& path, const std::string& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// Two channels of 17 x 20 x 5 in chunks of 1 x 2 x 8 x 8: every axis ends in
// a partial chunk.
json smallImage(int format, const std::string& compressor) {
    return json{{"format", format},
                {"shape", {2, 5, 20, 17}},
                {"chunks", {1, 2, 8, 8}},
                {"compressor", compressor},
                {"channels", {"membrane", "dna"}}};
}

void expectSmallImage(const fs::path& path, const std::string& dtype = "uint8") {
    const VolumeFileInfo info = inspectVolume(path);
    EXPECT_EQ(info.format, "ome-zarr");
    EXPECT_EQ(info.dims, glm::ivec3(17, 20, 5));
    EXPECT_EQ(info.channels, 2);
    EXPECT_EQ(info.levels, 1);
    EXPECT_EQ(info.level, 0);
    const std::array<int, 2> channels{1, 0};
    const std::vector<Volume> volumes = readVolumeChannels(path, channels);
    ASSERT_EQ(volumes.size(), 2u);
    EXPECT_EQ(volumes[0].name(), "dna");
    EXPECT_EQ(volumes[1].name(), "membrane");
    expectPattern(volumes[0], dtype, 1);
    expectPattern(volumes[1], dtype, 0);
}

class ZarrReaderV2CodecTest : public ::testing::TestWithParam<const char*> {};

TEST_P(ZarrReaderV2CodecTest, ReadsEveryVoxelThroughTheCompressor) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    expectSmallImage(writeZarr(dir.path() / "cell.ome.zarr", smallImage(2, GetParam())));
}

INSTANTIATE_TEST_SUITE_P(ZarrCompressors, ZarrReaderV2CodecTest,
                         ::testing::Values("none", "blosc-lz4", "blosc-zstd", "blosc-blosclz",
                                           "blosc-zlib", "zstd", "zlib", "gzip"),
                         [](const auto& param) {
                             std::string name = param.param;
                             std::replace(name.begin(), name.end(), '-', '_');
                             return name;
                         });

class ZarrReaderV3CodecTest : public ::testing::TestWithParam<const char*> {};

TEST_P(ZarrReaderV3CodecTest, ReadsEveryVoxelOfShardsThroughTheCompressor) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    json config = smallImage(3, GetParam());
    config["shards"] = {1, 4, 16, 16};
    expectSmallImage(writeZarr(dir.path() / "cell.ome.zarr", config));
}

INSTANTIATE_TEST_SUITE_P(ZarrCompressors, ZarrReaderV3CodecTest,
                         ::testing::Values("none", "blosc-lz4", "blosc-zstd", "zstd", "gzip"),
                         [](const auto& param) {
                             std::string name = param.param;
                             std::replace(name.begin(), name.end(), '-', '_');
                             return name;
                         });

TEST(ZarrReaderTest, DimensionSeparatorsAndKeyEncodings) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    json v2 = smallImage(2, "blosc-lz4");
    v2["separator"] = "/";
    const fs::path nested = writeZarr(dir.path() / "nested.ome.zarr", v2);
    ASSERT_TRUE(fs::exists(nested / "0" / "1" / "2" / "2" / "2"));
    expectSmallImage(nested);

    json v3 = smallImage(3, "zstd");
    v3["separator"] = ".";
    const fs::path dotted = writeZarr(dir.path() / "dotted.ome.zarr", v3);
    ASSERT_TRUE(fs::exists(dotted / "0" / "c.1.2.2.2"));
    expectSmallImage(dotted);

    v3["separator"] = ".";
    v3["key_encoding"] = "v2";
    const fs::path v2Keys = writeZarr(dir.path() / "v2keys.ome.zarr", v3);
    ASSERT_TRUE(fs::exists(v2Keys / "0" / "1.2.2.2"));
    expectSmallImage(v2Keys);
}

TEST(ZarrReaderTest, UnshardedV3AndShardIndexAtTheStartOrWithoutChecksum) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    expectSmallImage(writeZarr(dir.path() / "plain.ome.zarr", smallImage(3, "blosc-lz4")));
    json start = smallImage(3, "zstd");
    start["shards"] = {2, 4, 16, 16};
    start["index_location"] = "start";
    expectSmallImage(writeZarr(dir.path() / "start.ome.zarr", start));
    start["index_crc"] = false;
    start["index_location"] = "end";
    expectSmallImage(writeZarr(dir.path() / "nocrc.ome.zarr", start));
}

TEST(ZarrReaderTest, PyramidLevels) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    json config = smallImage(2, "blosc-lz4");
    config["levels"] = 2;
    config["scale"] = {1.0, 0.29, 0.05, 0.05};
    const fs::path path = writeZarr(dir.path() / "pyramid.ome.zarr", config);

    const VolumeFileInfo finest = inspectVolume(path);
    EXPECT_EQ(finest.levels, 2);
    EXPECT_EQ(finest.level, 0); // the default: the finest that fits
    EXPECT_EQ(finest.dims, glm::ivec3(17, 20, 5));

    const VolumeFileInfo coarse = inspectVolume(path, VolumeReadOptions{1});
    EXPECT_EQ(coarse.level, 1);
    EXPECT_EQ(coarse.dims, glm::ivec3(9, 10, 5));
    ASSERT_TRUE(coarse.voxelSizeUm);
    EXPECT_FLOAT_EQ(coarse.voxelSizeUm->x, 0.1f);
    EXPECT_FLOAT_EQ(coarse.voxelSizeUm->y, 0.1f);
    EXPECT_FLOAT_EQ(coarse.voxelSizeUm->z, 0.29f);
    const Volume volume = readVolumeChannel(path, 1, VolumeReadOptions{1});
    EXPECT_EQ(volume.dims(), glm::ivec3(9, 10, 5));
    expectPattern(volume, "uint8", 1, 1);

    for (const int level : {2, -1}) {
        const std::string what =
            dataFileError([&] { static_cast<void>(readVolumeChannel(path, 0, {level})); });
        EXPECT_TRUE(contains(what, (path / ".zattrs").string())) << what;
        EXPECT_TRUE(contains(what, "2 levels")) << what;
    }
}

TEST(ZarrReaderTest, LevelsOtherThanZeroAreRefusedForTiffAndSlices) {
    const ScratchDir dir;
    // A folder of slices is not taken for Zarr, and has one level.
    const fs::path slices = dir.path() / "slices";
    fs::create_directories(slices);
    const std::string what =
        dataFileError([&] { static_cast<void>(inspectVolume(slices, VolumeReadOptions{1})); });
    EXPECT_TRUE(contains(what, "1 level")) << what;
    const fs::path tiff = dir.write("x.tif", "not read");
    EXPECT_TRUE(contains(
        dataFileError([&] { static_cast<void>(readVolumeChannel(tiff, 0, VolumeReadOptions{2})); }),
        "1 level"));
}

TEST(ZarrReaderTest, AxisOrders) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    // t, c, z, y, x with two time points: time point 0 is read.
    const fs::path tczyx =
        writeZarr(dir.path() / "tczyx.ome.zarr",
                  {{"shape", {2, 2, 3, 9, 10}}, {"axes", "tczyx"}, {"chunks", {1, 1, 2, 4, 4}}});
    VolumeFileInfo info = inspectVolume(tczyx);
    EXPECT_EQ(info.dims, glm::ivec3(10, 9, 3));
    EXPECT_EQ(info.channels, 2);
    expectPattern(readVolumeChannel(tczyx, 1), "uint8", 1);

    const fs::path zyx = writeZarr(dir.path() / "zyx.ome.zarr", {{"format", 3},
                                                                 {"shape", {3, 9, 10}},
                                                                 {"axes", "zyx"},
                                                                 {"chunks", {2, 4, 4}},
                                                                 {"compressor", "gzip"}});
    info = inspectVolume(zyx);
    EXPECT_EQ(info.channels, 1);
    EXPECT_EQ(info.dims, glm::ivec3(10, 9, 3));
    expectPattern(readVolumeChannel(zyx), "uint8", 0);

    // A single plane: one z-slice whose depth is its pixel width.
    const fs::path cyx = writeZarr(dir.path() / "cyx.ome.zarr", {{"shape", {2, 9, 10}},
                                                                 {"axes", "cyx"},
                                                                 {"chunks", {1, 5, 5}},
                                                                 {"scale", {1.0, 0.2, 0.2}}});
    info = inspectVolume(cyx);
    EXPECT_EQ(info.dims, glm::ivec3(10, 9, 1));
    ASSERT_TRUE(info.voxelSizeUm);
    EXPECT_FLOAT_EQ(info.voxelSizeUm->z, 0.2f);
    expectPattern(readVolumeChannel(cyx, 1), "uint8", 1);

    // Fortran order chunks (Zarr v2's "order": "F").
    json fortran = smallImage(2, "zlib");
    fortran["order"] = "F";
    expectSmallImage(writeZarr(dir.path() / "fortran.ome.zarr", fortran));
}

TEST(ZarrReaderTest, UnitsScaleAndTranslation) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    const fs::path path =
        writeZarr(dir.path() / "units.ome.zarr",
                  {{"shape", {1, 2, 4, 4}},
                   {"scale", {1.0, 0.5, 100.0, 100.0}},
                   {"translation", {0.0, 2.0, 300.0, 400.0}},
                   {"multiscale_scale", {1.0, 2.0, 1.0, 1.0}},
                   {"units", {{"x", "nanometer"}, {"y", "nanometer"}, {"z", "millimeter"}}}});
    const VolumeFileInfo info = inspectVolume(path);
    ASSERT_TRUE(info.voxelSizeUm);
    EXPECT_FLOAT_EQ(info.voxelSizeUm->x, 0.1f);
    EXPECT_FLOAT_EQ(info.voxelSizeUm->y, 0.1f);
    EXPECT_FLOAT_EQ(info.voxelSizeUm->z, 1000.0f); // 0.5 x 2 mm
    EXPECT_FLOAT_EQ(info.originUm.x, 0.4f);
    EXPECT_FLOAT_EQ(info.originUm.y, 0.3f);
    EXPECT_FLOAT_EQ(info.originUm.z, 4000.0f); // 2 mm, scaled by the multiscale's 2
    const Volume volume = readVolumeChannel(path);
    EXPECT_EQ(volume.voxelSizeUm(), *info.voxelSizeUm);
    EXPECT_EQ(volume.originUm(), info.originUm);

    json attributes = test::readJsonFile(path / ".zattrs");
    attributes["multiscales"][0]["axes"][3]["unit"] = "parsec-ish";
    test::writeJsonFile(path / ".zattrs", attributes);
    const std::string what = dataFileError([&] { static_cast<void>(inspectVolume(path)); });
    EXPECT_TRUE(contains(what, ".zattrs")) << what;
    EXPECT_TRUE(contains(what, "parsec-ish")) << what;
}

TEST(ZarrReaderTest, ChannelNamesFromOmero) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    json config = smallImage(3, "zstd");
    config["shape"] = {3, 2, 4, 4};
    config["channels"] = {"membrane", "nucleus"}; // fewer labels than channels
    const VolumeFileInfo info = inspectVolume(writeZarr(dir.path() / "names.ome.zarr", config));
    EXPECT_EQ(info.channelNames, (std::vector<std::string>{"membrane", "nucleus", ""}));
}

TEST(ZarrReaderTest, SampleTypesAndByteOrders) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    const struct {
        const char* dtype;
        const char* endian;
        int format;
        VoxelType type;
    } cases[] = {
        {"uint16", "<", 2, VoxelType::UInt16},   {"uint16", ">", 2, VoxelType::UInt16},
        {"uint16", ">", 3, VoxelType::UInt16},   {"float32", "<", 2, VoxelType::Float32},
        {"float32", ">", 3, VoxelType::Float32}, {"int8", "<", 2, VoxelType::Float32},
        {"int16", ">", 2, VoxelType::Float32},   {"int16", "<", 3, VoxelType::Float32},
        {"float64", "<", 3, VoxelType::Float32},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(std::string(c.dtype) + " " + c.endian + " v" + std::to_string(c.format));
        json config = smallImage(c.format, "blosc-lz4");
        config["dtype"] = c.dtype;
        config["endian"] = c.endian;
        if (c.format == 3) {
            config["shards"] = {1, 4, 16, 16};
        }
        const fs::path path = writeZarr(
            dir.path() / (std::string(c.dtype) + c.endian + std::to_string(c.format)), config);
        EXPECT_EQ(inspectVolume(path).type, c.type);
        expectSmallImage(path, c.dtype);
    }
}

TEST(ZarrReaderTest, UnsupportedSampleTypesAreNamed) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    for (const int format : {2, 3}) {
        json config = smallImage(format, "none");
        config["dtype"] = "uint32";
        const fs::path path = writeZarr(dir.path() / ("u32-" + std::to_string(format)), config);
        const std::string what = dataFileError([&] { static_cast<void>(inspectVolume(path)); });
        EXPECT_TRUE(contains(what, (path / "0" / (format == 2 ? ".zarray" : "zarr.json")).string()))
            << what;
        EXPECT_TRUE(contains(what, format == 2 ? "<u4" : "uint32")) << what;
    }
}

TEST(ZarrReaderTest, MissingChunksAndShardEntriesAreTheFillValue) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    // Chunk (c 0, z 0, y 1, x 2) of 1 x 2 x 8 x 8 covers z 0-1, y 8-15, x 16.
    const auto inMissingChunk = [](int x, int y, int z) {
        return z < 2 && y >= 8 && y < 16 && x >= 16;
    };
    for (const int format : {2, 3}) {
        SCOPED_TRACE("Zarr v" + std::to_string(format));
        json config = smallImage(format, "zstd");
        config["fill_value"] = 7;
        config["missing"] = {{0, 0, 1, 2}};
        if (format == 3) {
            config["shards"] = {1, 4, 16, 16}; // an empty entry of a shard
        }
        const fs::path path = writeZarr(dir.path() / ("fill" + std::to_string(format)), config);
        expectPattern(readVolumeChannel(path, 0), "uint8", 0, 0, inMissingChunk, 7.0f);
        expectPattern(readVolumeChannel(path, 1), "uint8", 1);
    }
    // A whole shard missing: every shard entry of channel 1 in z 4.
    json config = smallImage(3, "gzip");
    config["shards"] = {1, 4, 16, 16};
    config["fill_value"] = 9;
    const fs::path path = writeZarr(dir.path() / "noshard", config);
    fs::remove(path / "0" / "c" / "1" / "1" / "0" / "0");
    expectPattern(
        readVolumeChannel(path, 1), "uint8", 1, 0,
        [](int x, int y, int z) { return z >= 4 && y < 16 && x < 16; }, 9.0f);
}

// ---- Corrupt and unsupported files -------------------------------------------

TEST(ZarrReaderTest, CorruptChunksNameTheChunk) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    const auto read = [](const fs::path& image) {
        const std::array<int, 2> channels{0, 1};
        static_cast<void>(readVolumeChannels(image, channels));
    };
    const auto expectNamed = [&](const fs::path& image, const fs::path& file,
                                 const std::string& reason) {
        const std::string what = dataFileError([&] { read(image); });
        EXPECT_TRUE(contains(what, file.string())) << what;
        EXPECT_TRUE(contains(what, reason)) << what;
    };

    // Truncated: a chunk stored without compression, cut short.
    fs::path image = writeZarr(dir.path() / "truncated", smallImage(2, "none"));
    fs::path chunk = image / "0" / "0.1.1.1";
    writeBytes(chunk, readBytes(chunk).substr(0, 100));
    expectNamed(image, chunk, "not the chunk's 128");

    // A blosc header that does not match the chunk's bytes.
    image = writeZarr(dir.path() / "blosc", smallImage(2, "blosc-lz4"));
    chunk = image / "0" / "1.2.0.1";
    std::string bytes = readBytes(chunk);
    bytes[12] = '\x7f'; // cbytes
    writeBytes(chunk, bytes);
    expectNamed(image, chunk, "blosc");

    // Valid compressed data of the wrong size.
    image = writeZarr(dir.path() / "size", smallImage(2, "zlib"));
    chunk = image / "0" / "0.0.0.0";
    const test::ProcessResult zlib = test::runProcess(
        {test::ZARR_PYTHON, "-c",
         "import sys, zlib; open(sys.argv[1], 'wb').write(zlib.compress(bytes(100)))",
         chunk.string()});
    ASSERT_EQ(zlib.exitCode, 0) << zlib.output;
    expectNamed(image, chunk, "not the chunk's 128");

    // Corrupt zstd and gzip streams.
    for (const char* compressor : {"zstd", "gzip"}) {
        image = writeZarr(dir.path() / compressor, smallImage(2, compressor));
        chunk = image / "0" / "1.1.1.1";
        bytes = readBytes(chunk);
        for (std::size_t i = 12; i < bytes.size(); i += 3) {
            bytes[i] = static_cast<char>(bytes[i] ^ 0x5a);
        }
        writeBytes(chunk, bytes);
        expectNamed(image, chunk, compressor);
    }

    // A shard index that points outside the shard (no checksum to catch it).
    json config = smallImage(3, "zstd");
    config["shards"] = {1, 4, 16, 16};
    config["index_crc"] = false;
    image = writeZarr(dir.path() / "shard-index", config);
    const fs::path shard = image / "0" / "c" / "0" / "0" / "0" / "0";
    bytes = readBytes(shard);
    bytes[bytes.size() - std::size_t{16 * 8} + 6] = '\x10'; // entry 0's offset, high bits
    writeBytes(shard, bytes);
    expectNamed(image, shard, "outside the shard");

    // A shard index whose crc32c does not match.
    config.erase("index_crc");
    image = writeZarr(dir.path() / "shard-crc", config);
    const fs::path checked = image / "0" / "c" / "0" / "0" / "0" / "0";
    bytes = readBytes(checked);
    bytes[bytes.size() - 10] = static_cast<char>(bytes[bytes.size() - 10] ^ 1);
    writeBytes(checked, bytes);
    expectNamed(image, checked, "crc32c");

    // A shard shorter than its index.
    writeBytes(checked, "tiny");
    expectNamed(image, checked, "index");

    // A chunk where a folder is (a separator mismatch).
    image = writeZarr(dir.path() / "folder", smallImage(2, "none"));
    fs::remove(image / "0" / "0.0.0.0");
    fs::create_directories(image / "0" / "0.0.0.0");
    expectNamed(image, image / "0" / "0.0.0.0", "folder");
}

TEST(ZarrReaderTest, MutatedChunksOnlyEverThrowDataFileError) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    json sharded = smallImage(3, "blosc-zstd");
    sharded["shards"] = {1, 4, 16, 16};
    const struct {
        fs::path image;
        fs::path chunk;
    } targets[] = {
        {writeZarr(dir.path() / "blosc", smallImage(2, "blosc-lz4")), "0/0.0.0.0"},
        {writeZarr(dir.path() / "zstd", smallImage(2, "zstd")), "0/0.0.0.0"},
        {writeZarr(dir.path() / "gzip", smallImage(2, "gzip")), "0/0.0.0.0"},
        {writeZarr(dir.path() / "shard", sharded), "0/c/0/0/0/0"},
    };
    std::uint64_t state = 0x2545F4914F6CDD1Dull;
    for (const auto& target : targets) {
        const fs::path chunk = target.image / target.chunk;
        const std::string original = readBytes(chunk);
        for (int i = 0; i < 150; ++i) {
            writeBytes(chunk, test::mutateBytes(original, state));
            try {
                const Volume volume = readVolumeChannel(target.image, 0);
                EXPECT_EQ(volume.dims(), glm::ivec3(17, 20, 5));
            } catch (const DataFileError& error) {
                EXPECT_TRUE(contains(error.what(), chunk.string())) << error.what();
            }
        }
    }
}

TEST(ZarrReaderTest, BrokenMetadataNamesTheFile) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    int made = 0;
    // A fresh small image (v2 or v3), edited by `edit`; the error must name
    // `file` (relative to the image) and `reason`.
    const auto expectRefused = [&](int format, const std::string& file, const std::string& reason,
                                   const std::function<void(const fs::path&)>& edit) {
        json config = smallImage(format, format == 2 ? "blosc-lz4" : "zstd");
        if (format == 3) {
            config["shards"] = {1, 4, 16, 16};
        }
        const fs::path image = writeZarr(dir.path() / ("image" + std::to_string(made++)), config);
        edit(image);
        const std::string what = dataFileError([&] {
            static_cast<void>(inspectVolume(image));
            static_cast<void>(readVolumeChannel(image, 0));
        });
        EXPECT_TRUE(contains(what, (image / file).string())) << what;
        EXPECT_TRUE(contains(what, reason)) << what;
    };
    const auto editJson = [](const fs::path& file, const std::function<void(json&)>& change) {
        json value = test::readJsonFile(file);
        change(value);
        test::writeJsonFile(file, value);
    };
    const auto editArray = [&](int format, const std::string& reason,
                               const std::function<void(json&)>& change) {
        const std::string file = format == 2 ? "0/.zarray" : "0/zarr.json";
        expectRefused(format, file, reason,
                      [&](const fs::path& image) { editJson(image / file, change); });
    };

    expectRefused(2, "0/.zarray", "missing",
                  [](const fs::path& i) { fs::remove(i / "0/.zarray"); });
    expectRefused(3, "0/zarr.json", "missing",
                  [](const fs::path& i) { fs::remove(i / "0/zarr.json"); });
    expectRefused(2, "0/.zarray", "parse error",
                  [](const fs::path& i) { writeBytes(i / "0/.zarray", "{\"shape\": [1,"); });
    expectRefused(3, "zarr.json", "parse error",
                  [](const fs::path& i) { writeBytes(i / "zarr.json", "not json"); });
    expectRefused(2, ".zattrs", "multiscales",
                  [](const fs::path& i) { writeBytes(i / ".zattrs", "{}"); });
    expectRefused(3, "zarr.json", "axes", [&](const fs::path& i) {
        editJson(i / "zarr.json",
                 [](json& v) { v["attributes"]["ome"]["multiscales"][0].erase("axes"); });
    });
    expectRefused(2, ".zattrs", "angle", [&](const fs::path& i) {
        editJson(i / ".zattrs", [](json& v) { v["multiscales"][0]["axes"][0]["name"] = "angle"; });
    });
    expectRefused(2, ".zattrs", "not a folder inside", [&](const fs::path& i) {
        editJson(i / ".zattrs",
                 [](json& v) { v["multiscales"][0]["datasets"][0]["path"] = "../../etc"; });
    });
    // The multiscales' axes and the array's dimensions disagree.
    editArray(2, "4 axes", [](json& v) {
        v["shape"] = {5, 20, 17};
        v["chunks"] = {2, 8, 8};
    });
    // Codecs, compressors and filters Marion does not read.
    editArray(2, "lzma", [](json& v) { v["compressor"] = {{"id", "lzma"}}; });
    editArray(2, "delta", [](json& v) { v["filters"] = {{{"id", "delta"}}}; });
    editArray(3, "lz4", [](json& v) {
        v["codecs"][0]["configuration"]["codecs"][1] = {{"name", "lz4"}};
    });
    editArray(3, "transpose", [](json& v) {
        v["codecs"].insert(v["codecs"].begin(), json::object({{"name", "transpose"}}));
    });
    // Shapes and chunks that are zero, negative, mismatched or absurd.
    editArray(2, "\"chunks\"[1]", [](json& v) { v["chunks"][1] = 0; });
    editArray(2, "\"shape\"[0]", [](json& v) { v["shape"][0] = -3; });
    editArray(3, "\"shape\"[2]", [](json& v) { v["shape"][2] = 0; });
    editArray(2, "dimensions", [](json& v) { v["chunks"] = {1, 2, 8}; });
    editArray(3, "do not divide", [](json& v) {
        v["codecs"][0]["configuration"]["chunk_shape"] = {1, 3, 8, 8};
    });
    editArray(2, "volume limit", [](json& v) { v["shape"] = {2, 100000, 100000, 100000}; });
    editArray(3, "volume limit", [](json& v) {
        v["shape"] = {2, 4503599627370496LL, 4503599627370496LL, 17};
    });
    editArray(2, "limit", [](json& v) { v["chunks"] = {2, 100000, 100000, 1000}; });
    editArray(2, "dtype", [](json& v) { v["dtype"] = json::array({{"a", "<u1"}}); });
    editArray(3, "\"fill_value\"", [](json& v) { v["fill_value"] = 300; });
}

TEST(ZarrReaderTest, ChannelOutOfRangeIsRefused) {
    MARION_REQUIRE_ZARR_WRITER();
    const ScratchDir dir;
    const fs::path image = writeZarr(dir.path() / "c.ome.zarr", smallImage(2, "none"));
    const std::string what = dataFileError([&] { static_cast<void>(readVolumeChannel(image, 2)); });
    EXPECT_TRUE(contains(what, "2 channels")) << what;
}

} // namespace
} // namespace marion
