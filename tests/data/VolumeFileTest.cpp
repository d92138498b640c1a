// TIFF, OME-TIFF and ImageJ volumes: every input is written at run time with
// libtiff (VolumeTestFiles.h), so each test states the file it reads.

#include "TestSupport.h"
#include "VolumeTestFiles.h"

#include <marion/core/Error.h>
#include <marion/data/VolumeFile.h>

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <string_view>
#include <thread>

namespace marion {
namespace {

using test::ScratchDir;
using test::TiffSpec;
using test::writeTiff;

bool contains(const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos;
}

// The value a voxel read from `spec` must have: the generator's value stored
// as the file's sample type, then read as the volume's voxel type.
float storedValue(const TiffSpec& spec, double value) {
    std::array<std::uint8_t, 8> bytes{};
    test::storeSample(bytes.data(), spec, value);
    if (spec.sampleFormat == SAMPLEFORMAT_IEEEFP) {
        float v = 0.0f;
        std::memcpy(&v, bytes.data(), 4);
        return v;
    }
    const bool isSigned = spec.sampleFormat == SAMPLEFORMAT_INT;
    if (spec.bits == 8) {
        return isSigned ? static_cast<float>(static_cast<std::int8_t>(bytes[0]))
                        : static_cast<float>(bytes[0]);
    }
    std::uint16_t v = 0;
    std::memcpy(&v, bytes.data(), 2);
    return isSigned ? static_cast<float>(static_cast<std::int16_t>(v)) : static_cast<float>(v);
}

// Every voxel of `volume` equals sample `sample` of page pageOf(z) of `spec`.
void expectVoxels(
    const Volume& volume, const TiffSpec& spec, int sample,
    const std::function<int(int)>& pageOf = [](int z) { return z; }) {
    const glm::ivec3 dims = volume.dims();
    for (int z = 0; z < dims.z; ++z) {
        for (int y = 0; y < dims.y; ++y) {
            for (int x = 0; x < dims.x; ++x) {
                ASSERT_EQ(volume.valueAt(x, y, z),
                          storedValue(spec, spec.value(x, y, pageOf(z), sample)))
                    << "voxel (" << x << ", " << y << ", " << z << ") of sample " << sample;
            }
        }
    }
}

// Runs `read`, which must throw DataFileError, and returns the error.
template <class F> DataFileError dataFileError(F&& read) {
    try {
        read();
    } catch (const DataFileError& error) {
        return error;
    }
    ADD_FAILURE() << "no DataFileError was thrown";
    return DataFileError("", "", "");
}

std::string omeXml(const std::string& pixelsAttributes, const std::string& inner) {
    return R"(<?xml version="1.0" encoding="UTF-8"?>)"
           R"(<OME xmlns="http://www.openmicroscopy.org/Schemas/OME/2016-06">)"
           R"(<Image ID="Image:0" Name="cell"><Pixels ID="Pixels:0" )" +
           pixelsAttributes + ">" + inner + "</Pixels></Image></OME>";
}

std::string channelElements(const std::vector<std::string>& names) {
    std::string xml;
    for (std::size_t c = 0; c < names.size(); ++c) {
        xml += R"(<Channel ID="Channel:0:)" + std::to_string(c) +
               R"(" SamplesPerPixel="1" Name=")" + names[c] + R"("/>)";
    }
    return xml;
}

TEST(VolumeFileTest, StripsAndTilesWithEveryCodecDecodeTheSameVoxels) {
    const ScratchDir scratch;
    struct Type {
        int bits;
        int format;
        VoxelType voxel;
    };
    const Type types[] = {{8, SAMPLEFORMAT_UINT, VoxelType::UInt8},
                          {16, SAMPLEFORMAT_UINT, VoxelType::UInt16},
                          {32, SAMPLEFORMAT_IEEEFP, VoxelType::Float32}};
    const int codecs[] = {COMPRESSION_NONE, COMPRESSION_LZW, COMPRESSION_ADOBE_DEFLATE,
                          COMPRESSION_PACKBITS};
    int n = 0;
    for (const Type& type : types) {
        for (const int codec : codecs) {
            for (const int layout : {0, 1, 2}) { // strips of 2 rows, one strip, tiles
                TiffSpec spec;
                spec.width = 37; // tiles of 16 leave partial tiles on both edges
                spec.height = 21;
                spec.pages = 3;
                spec.bits = type.bits;
                spec.sampleFormat = type.format;
                spec.compression = codec;
                spec.predictor = codec == COMPRESSION_ADOBE_DEFLATE && type.bits != 32 ? 2 : 0;
                spec.rowsPerStrip = layout == 0 ? 2 : spec.height;
                spec.tiled = layout == 2;
                spec.value = [](int x, int y, int page, int) {
                    return x * 17 + y * 5 + page * 31 + 0.25 * (x % 3);
                };
                const auto path = scratch.path() / ("v" + std::to_string(n++) + ".tif");
                writeTiff(path, spec);
                SCOPED_TRACE(::testing::Message()
                             << "bits " << type.bits << " codec " << codec << " layout " << layout);
                const VolumeFileInfo info = inspectVolume(path);
                EXPECT_EQ(info.dims, glm::ivec3(37, 21, 3));
                EXPECT_EQ(info.channels, 1);
                EXPECT_EQ(info.type, type.voxel);
                EXPECT_EQ(info.format, "tiff");
                EXPECT_FALSE(info.voxelSizeUm.has_value());
                const Volume volume = readVolumeChannel(path);
                EXPECT_EQ(volume.type(), type.voxel);
                EXPECT_EQ(volume.voxelSizeUm(), glm::vec3(1.0f));
                EXPECT_EQ(volume.originUm(), glm::vec3(0.0f));
                ASSERT_NO_FATAL_FAILURE(expectVoxels(volume, spec, 0));
            }
        }
    }
}

TEST(VolumeFileTest, SixteenBitKeepsTheFullRange) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.width = 64;
    spec.height = 16;
    spec.pages = 2;
    spec.bits = 16;
    spec.compression = COMPRESSION_LZW;
    spec.value = [](int x, int y, int page, int) -> double {
        if (x == 0 && y == 0 && page == 0) {
            return 0;
        }
        if (x == 63 && y == 15 && page == 1) {
            return 65535;
        }
        return 1 + (x * 4099 + y * 257 + page * 1021) % 65534;
    };
    writeTiff(scratch.path() / "full.tif", spec);
    const Volume volume = readVolumeChannel(scratch.path() / "full.tif");
    const ValueRange range = volume.valueRange();
    EXPECT_EQ(range.min, 0.0);
    EXPECT_EQ(range.max, 65535.0);
    ASSERT_NO_FATAL_FAILURE(expectVoxels(volume, spec, 0));
}

TEST(VolumeFileTest, BigEndianAndBigTiffFilesRead) {
    const ScratchDir scratch;
    for (const bool bigTiff : {false, true}) {
        for (const bool bigEndian : {false, true}) {
            for (const int bits : {16, 32}) {
                TiffSpec spec;
                spec.width = 20;
                spec.height = 9;
                spec.pages = 2;
                spec.bits = bits;
                spec.sampleFormat = bits == 32 ? SAMPLEFORMAT_IEEEFP : SAMPLEFORMAT_UINT;
                spec.compression = COMPRESSION_ADOBE_DEFLATE;
                spec.bigTiff = bigTiff;
                spec.bigEndian = bigEndian;
                spec.value = [](int x, int y, int page, int) {
                    return 300 * x + 7 * y + page;
                };
                const auto path =
                    scratch.path() / ("order" + std::to_string(bigTiff) +
                                      std::to_string(bigEndian) + std::to_string(bits) + ".tif");
                writeTiff(path, spec);
                SCOPED_TRACE(::testing::Message() << "BigTIFF " << bigTiff << " big-endian "
                                                  << bigEndian << " bits " << bits);
                ASSERT_NO_FATAL_FAILURE(expectVoxels(readVolumeChannel(path), spec, 0));
            }
        }
    }
}

TEST(VolumeFileTest, SignedSixteenBitIsConvertedExactlyToFloat) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.bits = 16;
    spec.sampleFormat = SAMPLEFORMAT_INT;
    spec.pages = 2;
    spec.value = [](int x, int y, int page, int) {
        return -32768 + x * 9000 + y * 11 + page;
    };
    writeTiff(scratch.path() / "signed.tif", spec);
    EXPECT_EQ(inspectVolume(scratch.path() / "signed.tif").type, VoxelType::Float32);
    const Volume volume = readVolumeChannel(scratch.path() / "signed.tif");
    EXPECT_EQ(volume.valueAt(0, 0, 0), -32768.0f);
    ASSERT_NO_FATAL_FAILURE(expectVoxels(volume, spec, 0));
}

TEST(VolumeFileTest, SamplesPerPixelAreChannelsInBothPlanarConfigurations) {
    const ScratchDir scratch;
    for (const bool separate : {false, true}) {
        for (const bool tiled : {false, true}) {
            TiffSpec spec;
            spec.width = 19;
            spec.height = 18;
            spec.pages = 4;
            spec.samples = 3;
            spec.separate = separate;
            spec.tiled = tiled;
            spec.compression = COMPRESSION_LZW;
            const auto path = scratch.path() /
                              ("rgb" + std::to_string(separate) + std::to_string(tiled) + ".tif");
            writeTiff(path, spec);
            SCOPED_TRACE(::testing::Message() << "separate " << separate << " tiled " << tiled);
            const VolumeFileInfo info = inspectVolume(path);
            EXPECT_EQ(info.channels, 3);
            EXPECT_EQ(info.channelNames, std::vector<std::string>(3));
            EXPECT_EQ(info.dims, glm::ivec3(19, 18, 4));
            ASSERT_NO_FATAL_FAILURE(expectVoxels(readVolumeChannel(path, 1), spec, 1));
            const std::array<int, 3> order = {2, 0, 2};
            const std::vector<Volume> volumes = readVolumeChannels(path, order);
            ASSERT_EQ(volumes.size(), 3u);
            ASSERT_NO_FATAL_FAILURE(expectVoxels(volumes[0], spec, 2));
            ASSERT_NO_FATAL_FAILURE(expectVoxels(volumes[1], spec, 0));
            EXPECT_EQ(volumes[2].voxels<std::uint8_t>(), volumes[0].voxels<std::uint8_t>());
        }
    }
}

TEST(VolumeFileTest, OmeXmlGivesChannelsNamesAndMicrometres) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.pages = 6; // XYCZT: page = z * 2 + c
    spec.description = omeXml(
        R"(DimensionOrder="XYCZT" Type="uint8" SizeX="8" SizeY="6" SizeZ="3" SizeC="2" SizeT="1" )"
        R"(PhysicalSizeX="0.0541" PhysicalSizeXUnit="µm" PhysicalSizeY="0.0541" )"
        R"(PhysicalSizeZ="0.29" PhysicalSizeZUnit="µm")",
        channelElements({"membrane_mask", "mitochondria"}) +
            R"(<TiffData IFD="0" PlaneCount="6"/>)");
    const auto path = scratch.path() / "cell.ome.tif";
    writeTiff(path, spec);
    const VolumeFileInfo info = inspectVolume(path);
    EXPECT_EQ(info.format, "ome-tiff");
    EXPECT_EQ(info.dims, glm::ivec3(8, 6, 3));
    EXPECT_EQ(info.channels, 2);
    EXPECT_EQ(info.channelNames, (std::vector<std::string>{"membrane_mask", "mitochondria"}));
    ASSERT_TRUE(info.voxelSizeUm.has_value());
    EXPECT_FLOAT_EQ(info.voxelSizeUm->x, 0.0541f); // PhysicalSizeYUnit absent: µm by default
    EXPECT_FLOAT_EQ(info.voxelSizeUm->y, 0.0541f);
    EXPECT_FLOAT_EQ(info.voxelSizeUm->z, 0.29f);
    const Volume mito = readVolumeChannel(path, 1);
    EXPECT_EQ(mito.name(), "mitochondria");
    EXPECT_EQ(mito.voxelSizeUm(), *info.voxelSizeUm);
    ASSERT_NO_FATAL_FAILURE(expectVoxels(mito, spec, 0, [](int z) { return z * 2 + 1; }));
}

TEST(VolumeFileTest, OmePhysicalSizeUnitsConvertToMicrometres) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.pages = 2;
    spec.description = omeXml(
        R"(DimensionOrder="XYZCT" Type="uint8" SizeX="8" SizeY="6" SizeZ="2" SizeC="1" SizeT="1" )"
        R"(PhysicalSizeX="54.1" PhysicalSizeXUnit="nm" PhysicalSizeY="541" PhysicalSizeYUnit="Å" )"
        R"(PhysicalSizeZ="0.00029" PhysicalSizeZUnit="mm")",
        "<TiffData/>");
    writeTiff(scratch.path() / "nm.ome.tif", spec);
    const VolumeFileInfo info = inspectVolume(scratch.path() / "nm.ome.tif");
    ASSERT_TRUE(info.voxelSizeUm.has_value());
    EXPECT_FLOAT_EQ(info.voxelSizeUm->x, 0.0541f);
    EXPECT_FLOAT_EQ(info.voxelSizeUm->y, 0.0541f);
    EXPECT_FLOAT_EQ(info.voxelSizeUm->z, 0.29f);
    EXPECT_EQ(info.channelNames, std::vector<std::string>(1)); // no Channel element: unnamed

    spec.description = omeXml(
        R"(DimensionOrder="XYZCT" Type="uint8" SizeX="8" SizeY="6" SizeZ="2" SizeC="1" SizeT="1" )"
        R"(PhysicalSizeX="3" PhysicalSizeXUnit="parsec")",
        "");
    writeTiff(scratch.path() / "parsec.ome.tif", spec);
    const DataFileError error =
        dataFileError([&] { (void)inspectVolume(scratch.path() / "parsec.ome.tif"); });
    EXPECT_EQ(error.where(), "OME-XML");
    EXPECT_TRUE(contains(error.why(), "parsec")) << error.what();
}

TEST(VolumeFileTest, DimensionOrderDecidesWhichPagesAChannelReads) {
    const ScratchDir scratch;
    struct Case {
        const char* order;
        std::function<int(int z, int c)> page; // for SizeZ 3, SizeC 2
    };
    const Case cases[] = {
        {"XYZCT",
         [](int z, int c) {
             return c * 3 + z;
         }},
        {"XYCZT",
         [](int z, int c) {
             return z * 2 + c;
         }},
        {"XYZTC",
         [](int z, int c) {
             return c * 3 + z;
         }},
        {"XYTZC",
         [](int z, int c) {
             return c * 3 + z;
         }},
    };
    for (const Case& test : cases) {
        TiffSpec spec;
        spec.pages = 6;
        spec.value = [](int x, int y, int page, int) {
            return page * 40 + x + y;
        };
        spec.description =
            omeXml(std::string(R"(DimensionOrder=")") + test.order +
                       R"(" Type="uint8" SizeX="8" SizeY="6" SizeZ="3" SizeC="2" SizeT="1")",
                   channelElements({"a", "b"}));
        const auto path = scratch.path() / (std::string(test.order) + ".ome.tif");
        writeTiff(path, spec);
        SCOPED_TRACE(test.order);
        const std::array<int, 2> both = {1, 0};
        const std::vector<Volume> volumes = readVolumeChannels(path, both);
        ASSERT_EQ(volumes.size(), 2u);
        EXPECT_EQ(volumes[0].name(), "b");
        EXPECT_EQ(volumes[1].name(), "a");
        ASSERT_NO_FATAL_FAILURE(
            expectVoxels(volumes[0], spec, 0, [&](int z) { return test.page(z, 1); }));
        ASSERT_NO_FATAL_FAILURE(
            expectVoxels(volumes[1], spec, 0, [&](int z) { return test.page(z, 0); }));
    }
}

TEST(VolumeFileTest, PrefixedOldSchemaTimeSeriesReadsTimePointZero) {
    // OME 2013-06 with a namespace prefix; XYZTC with SizeT 2: plane = z + 2 (t + 2 c).
    const ScratchDir scratch;
    TiffSpec spec;
    spec.pages = 8;
    spec.value = [](int x, int y, int page, int) {
        return page * 30 + x * y;
    };
    spec.description =
        R"(<?xml version="1.0"?><ome:OME xmlns:ome="http://www.openmicroscopy.org/Schemas/OME/2013-06">)"
        R"(<ome:Image ID="Image:0"><ome:Pixels DimensionOrder="XYZTC" Type="uint8" SizeX="8" )"
        R"(SizeY="6" SizeZ="2" SizeC="2" SizeT="2"><ome:Channel Name="dna"/><ome:Channel )"
        R"(Name="tubulin"/><ome:TiffData/></ome:Pixels></ome:Image></ome:OME>)";
    writeTiff(scratch.path() / "time.ome.tif", spec);
    const VolumeFileInfo info = inspectVolume(scratch.path() / "time.ome.tif");
    EXPECT_EQ(info.dims, glm::ivec3(8, 6, 2));
    EXPECT_EQ(info.channelNames, (std::vector<std::string>{"dna", "tubulin"}));
    const Volume tubulin = readVolumeChannel(scratch.path() / "time.ome.tif", 1);
    ASSERT_NO_FATAL_FAILURE(expectVoxels(tubulin, spec, 0, [](int z) { return z + 4; }));
}

TEST(VolumeFileTest, TiffDataElementsPlaceChannelsAtTheirIfds) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.pages = 5; // page 4 belongs to no plane
    spec.value = [](int x, int y, int page, int) {
        return page * 50 + x + 2 * y;
    };
    spec.description = omeXml(
        R"(DimensionOrder="XYZCT" Type="uint8" SizeX="8" SizeY="6" SizeZ="2" SizeC="2" SizeT="1")",
        R"(<TiffData IFD="0" FirstC="1" PlaneCount="2"/><TiffData IFD="2" PlaneCount="2"/>)");
    writeTiff(scratch.path() / "ifd.ome.tif", spec);
    const std::array<int, 2> both = {0, 1};
    const std::vector<Volume> volumes = readVolumeChannels(scratch.path() / "ifd.ome.tif", both);
    ASSERT_NO_FATAL_FAILURE(expectVoxels(volumes[0], spec, 0, [](int z) { return 2 + z; }));
    ASSERT_NO_FATAL_FAILURE(expectVoxels(volumes[1], spec, 0, [](int z) { return z; }));
}

TEST(VolumeFileTest, ImageJHyperstackMetadata) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.pages = 6; // XYCZT: page = z * 2 + c
    spec.bits = 16;
    spec.value = [](int x, int y, int page, int) {
        return page * 1000 + x + y;
    };
    spec.description = "ImageJ=1.54f\nimages=6\nchannels=2\nslices=3\nhyperstack=true\n"
                       "mode=composite\nunit=micron\nspacing=0.5\nloop=false\n";
    spec.xResolution = 4.0; // pixels per micron
    writeTiff(scratch.path() / "ij.tif", spec);
    const VolumeFileInfo info = inspectVolume(scratch.path() / "ij.tif");
    EXPECT_EQ(info.format, "imagej-tiff");
    EXPECT_EQ(info.dims, glm::ivec3(8, 6, 3));
    EXPECT_EQ(info.channels, 2);
    EXPECT_EQ(info.type, VoxelType::UInt16);
    ASSERT_TRUE(info.voxelSizeUm.has_value());
    EXPECT_EQ(*info.voxelSizeUm, glm::vec3(0.25f, 0.25f, 0.5f));
    ASSERT_NO_FATAL_FAILURE(expectVoxels(readVolumeChannel(scratch.path() / "ij.tif", 1), spec, 0,
                                         [](int z) { return z * 2 + 1; }));

    // Uncalibrated ImageJ stacks say nothing about the voxel size.
    spec.description = "ImageJ=1.48s\nimages=6\nslices=6\nloop=false\n";
    writeTiff(scratch.path() / "plain-ij.tif", spec);
    const VolumeFileInfo plain = inspectVolume(scratch.path() / "plain-ij.tif");
    EXPECT_EQ(plain.dims, glm::ivec3(8, 6, 6));
    EXPECT_FALSE(plain.voxelSizeUm.has_value());
}

TEST(VolumeFileTest, PlainTiffResolutionTagsGiveThePixelSize) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.pages = 2;
    spec.xResolution = 20000.0; // pixels per cm: 0.5 µm
    spec.yResolution = 10000.0;
    spec.resolutionUnit = RESUNIT_CENTIMETER;
    writeTiff(scratch.path() / "cm.tif", spec);
    const VolumeFileInfo info = inspectVolume(scratch.path() / "cm.tif");
    ASSERT_TRUE(info.voxelSizeUm.has_value());
    EXPECT_FLOAT_EQ(info.voxelSizeUm->x, 0.5f);
    EXPECT_FLOAT_EQ(info.voxelSizeUm->y, 1.0f);
    EXPECT_FLOAT_EQ(info.voxelSizeUm->z, 0.5f); // no z step in a plain TIFF: taken as x
    EXPECT_EQ(readVolumeChannel(scratch.path() / "cm.tif").voxelSizeUm(), *info.voxelSizeUm);

    spec.resolutionUnit = RESUNIT_NONE;
    writeTiff(scratch.path() / "none.tif", spec);
    EXPECT_FALSE(inspectVolume(scratch.path() / "none.tif").voxelSizeUm.has_value());
}

TEST(VolumeFileTest, ConcurrentReadsAgree) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.width = 64;
    spec.height = 32;
    spec.pages = 5;
    spec.samples = 3;
    spec.compression = COMPRESSION_ADOBE_DEFLATE;
    writeTiff(scratch.path() / "shared.tif", spec);
    const Volume reference = readVolumeChannel(scratch.path() / "shared.tif", 2);
    std::array<bool, 4> same{};
    std::vector<std::thread> threads;
    for (std::size_t t = 0; t < same.size(); ++t) {
        threads.emplace_back([&, t] {
            bool ok = true;
            for (int i = 0; i < 5; ++i) {
                ok = ok &&
                     readVolumeChannel(scratch.path() / "shared.tif", 2).voxels<std::uint8_t>() ==
                         reference.voxels<std::uint8_t>();
            }
            same[t] = ok;
        });
    }
    for (std::thread& thread : threads) {
        thread.join();
    }
    EXPECT_EQ(same, (std::array<bool, 4>{true, true, true, true}));
}

// ---- Malformed and unsupported files --------------------------------------

TEST(VolumeFileTest, TruncatedFileIsADataFileError) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.width = 32;
    spec.height = 32;
    spec.pages = 4;
    const auto path = scratch.path() / "cut.tif";
    writeTiff(path, spec);
    std::vector<std::uint8_t> bytes = test::fileBytes(path);
    bytes.resize(bytes.size() * 6 / 10);
    test::writeBytes(path, bytes);
    const DataFileError error = dataFileError([&] { (void)readVolumeChannel(path); });
    EXPECT_EQ(error.file(), path.string());
    EXPECT_TRUE(error.where().starts_with("page ")) << error.what();
    EXPECT_NE(dataFileError([&] { (void)inspectVolume(path); }).file(), "");
}

TEST(VolumeFileTest, CorruptStripOrTileNamesItsPageAndKeepsLibtiffOffStderr) {
    const ScratchDir scratch;
    for (const bool tiled : {false, true}) {
        TiffSpec spec;
        spec.width = 64;
        spec.height = 64;
        spec.pages = 3;
        spec.rowsPerStrip = 64;
        spec.tiled = tiled;
        spec.tileWidth = 64;
        spec.tileHeight = 64;
        spec.compression = COMPRESSION_ADOBE_DEFLATE;
        spec.value = [](int x, int y, int page, int) {
            return (x * y + page) % 251;
        };
        const auto path = scratch.path() / (tiled ? "tiles.tif" : "strips.tif");
        writeTiff(path, spec);
        std::vector<std::uint8_t> bytes = test::fileBytes(path);
        const std::uint64_t at = test::strileOffset(path, 1, 0);
        for (std::uint64_t i = at + 2; i < at + 40; ++i) {
            bytes[i] = static_cast<std::uint8_t>(0xA5 ^ i);
        }
        test::writeBytes(path, bytes);
        ::testing::internal::CaptureStderr();
        const DataFileError error = dataFileError([&] { (void)readVolumeChannel(path); });
        const std::string printed = ::testing::internal::GetCapturedStderr();
        EXPECT_EQ(error.file(), path.string());
        EXPECT_EQ(error.where(), "page 1");
        EXPECT_TRUE(contains(error.why(), tiled ? "tile 0" : "strip 0")) << error.what();
        EXPECT_TRUE(contains(error.why(), "libtiff:")) << error.what();
        EXPECT_EQ(printed, "");
    }
}

TEST(VolumeFileTest, StripRunningPastTheEndOfTheFile) {
    // Page 1's only strip is moved to 10 bytes before the end of the file
    // (its directory stays readable), as in a file cut short after its IFDs.
    const ScratchDir scratch;
    TiffSpec spec;
    spec.width = 32;
    spec.height = 16;
    spec.pages = 3;
    spec.rowsPerStrip = 16;
    const auto path = scratch.path() / "short-strip.tif";
    writeTiff(path, spec);
    std::vector<std::uint8_t> bytes = test::fileBytes(path);
    const std::size_t ifd = test::directoryOffset(path, 1);
    const std::size_t entries = bytes[ifd] | (std::size_t{bytes[ifd + 1]} << 8);
    bool patched = false;
    for (std::size_t e = 0; e < entries; ++e) {
        std::uint8_t* entry = &bytes[ifd + 2 + 12 * e];
        if ((entry[0] | (entry[1] << 8)) == TIFFTAG_STRIPOFFSETS) {
            const auto offset = static_cast<std::uint32_t>(bytes.size() - 10);
            for (int b = 0; b < 4; ++b) {
                entry[8 + b] = static_cast<std::uint8_t>(offset >> (8 * b));
            }
            patched = true;
        }
    }
    ASSERT_TRUE(patched);
    test::writeBytes(path, bytes);
    EXPECT_EQ(inspectVolume(path).dims, glm::ivec3(32, 16, 3)); // headers are intact
    const DataFileError error = dataFileError([&] { (void)readVolumeChannel(path); });
    EXPECT_EQ(error.file(), path.string());
    EXPECT_EQ(error.where(), "page 1");
    EXPECT_TRUE(contains(error.why(), "strip 0")) << error.what();
}

TEST(VolumeFileTest, OmeRgbPagesNameEachSample) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.pages = 2;
    spec.samples = 3;
    spec.description = omeXml(
        R"(DimensionOrder="XYCZT" Type="uint8" SizeX="8" SizeY="6" SizeZ="2" SizeC="3" SizeT="1")",
        R"(<Channel ID="Channel:0:0" SamplesPerPixel="3" Name="brightfield"/><TiffData/>)");
    writeTiff(scratch.path() / "rgb.ome.tif", spec);
    const VolumeFileInfo info = inspectVolume(scratch.path() / "rgb.ome.tif");
    EXPECT_EQ(info.channels, 3);
    EXPECT_EQ(info.dims, glm::ivec3(8, 6, 2));
    EXPECT_EQ(info.channelNames, std::vector<std::string>(3, "brightfield"));
    ASSERT_NO_FATAL_FAILURE(
        expectVoxels(readVolumeChannel(scratch.path() / "rgb.ome.tif", 2), spec, 2));
    EXPECT_TRUE(readVolumeChannels(scratch.path() / "rgb.ome.tif", {}).empty());
}

TEST(VolumeFileTest, OmeXmlClaimingMorePlanesThanPages) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.pages = 6;
    spec.description = omeXml(
        R"(DimensionOrder="XYZCT" Type="uint8" SizeX="8" SizeY="6" SizeZ="4" SizeC="2" SizeT="1")",
        "");
    const auto path = scratch.path() / "short.ome.tif";
    writeTiff(path, spec);
    const DataFileError error = dataFileError([&] { (void)inspectVolume(path); });
    EXPECT_EQ(error.file(), path.string());
    EXPECT_EQ(error.where(), "OME-XML");
    EXPECT_TRUE(contains(error.why(), "4 x 2 x 1")) << error.what();
    EXPECT_TRUE(contains(error.why(), "6 pages")) << error.what();

    // A TiffData block that points past the last page.
    spec.description = omeXml(
        R"(DimensionOrder="XYZCT" Type="uint8" SizeX="8" SizeY="6" SizeZ="2" SizeC="1" SizeT="1")",
        R"(<TiffData IFD="5" PlaneCount="2"/>)");
    writeTiff(path, spec);
    EXPECT_TRUE(
        contains(dataFileError([&] { (void)readVolumeChannel(path); }).why(), "points past"));
}

TEST(VolumeFileTest, OmeXmlThatDisagreesWithThePages) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.pages = 2;
    const auto path = scratch.path() / "disagree.ome.tif";
    spec.description = omeXml(
        R"(DimensionOrder="XYZCT" Type="uint16" SizeX="8" SizeY="6" SizeZ="2" SizeC="1" SizeT="1")",
        "");
    writeTiff(path, spec);
    EXPECT_TRUE(contains(dataFileError([&] { (void)inspectVolume(path); }).why(), "uint16"));
    spec.description = omeXml(
        R"(DimensionOrder="XYZCT" Type="uint8" SizeX="9" SizeY="6" SizeZ="2" SizeC="1" SizeT="1")",
        "");
    writeTiff(path, spec);
    EXPECT_TRUE(contains(dataFileError([&] { (void)inspectVolume(path); }).why(), "9x6"));
    spec.description = omeXml(
        R"(DimensionOrder="XYZQT" Type="uint8" SizeX="8" SizeY="6" SizeZ="2" SizeC="1" SizeT="1")",
        "");
    writeTiff(path, spec);
    EXPECT_TRUE(contains(dataFileError([&] { (void)inspectVolume(path); }).why(), "XYZQT"));
}

TEST(VolumeFileTest, BrokenOmeXmlIsAnErrorNotAPlainStack) {
    // Decision: an ImageDescription that starts like OME-XML but does not parse
    // is an error. Falling back to a plain stack would read SizeC x SizeZ pages
    // as z and silently interleave the channels.
    const ScratchDir scratch;
    TiffSpec spec;
    spec.pages = 2;
    spec.description = R"(<?xml version="1.0"?><OME><Image><Pixels SizeX="8")";
    const auto path = scratch.path() / "broken.ome.tif";
    writeTiff(path, spec);
    const DataFileError error = dataFileError([&] { (void)inspectVolume(path); });
    EXPECT_EQ(error.file(), path.string());
    EXPECT_EQ(error.where(), "OME-XML");
    EXPECT_TRUE(contains(error.why(), "does not parse")) << error.what();

    // XML that is not OME is just a description.
    spec.description = R"(<?xml version="1.0"?><acquisition laser="488"/>)";
    writeTiff(scratch.path() / "other.tif", spec);
    EXPECT_EQ(inspectVolume(scratch.path() / "other.tif").format, "tiff");
}

TEST(VolumeFileTest, NonFiniteFloatSamplesNameThePageAndPixel) {
    const ScratchDir scratch;
    for (const double bad :
         {std::numeric_limits<double>::quiet_NaN(), -std::numeric_limits<double>::infinity()}) {
        TiffSpec spec;
        spec.bits = 32;
        spec.sampleFormat = SAMPLEFORMAT_IEEEFP;
        spec.pages = 3;
        spec.value = [bad](int x, int y, int page, int) {
            return page == 1 && x == 3 && y == 2 ? bad : x + 0.5 * y;
        };
        const auto path = scratch.path() / "nan.tif";
        writeTiff(path, spec);
        const DataFileError error = dataFileError([&] { (void)readVolumeChannel(path); });
        EXPECT_EQ(error.file(), path.string());
        EXPECT_EQ(error.where(), "page 1");
        EXPECT_TRUE(contains(error.why(), "(3, 2)")) << error.what();
        EXPECT_TRUE(contains(error.why(), std::isnan(bad) ? "NaN" : "infinite")) << error.what();
    }
}

TEST(VolumeFileTest, ChannelOutOfRange) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.samples = 3;
    const auto path = scratch.path() / "rgb.tif";
    writeTiff(path, spec);
    for (const int channel : {3, -1}) {
        const DataFileError error = dataFileError([&] { (void)readVolumeChannel(path, channel); });
        EXPECT_EQ(error.file(), path.string());
        EXPECT_EQ(error.where(), "channel " + std::to_string(channel));
        EXPECT_TRUE(contains(error.why(), "3 channels")) << error.what();
    }
}

TEST(VolumeFileTest, PagesOfDifferentSizes) {
    const ScratchDir scratch;
    TiffSpec spec;
    spec.pages = 3;
    spec.pageWidth = [](int page) {
        return page == 2 ? 7 : 8;
    };
    const auto path = scratch.path() / "sizes.tif";
    writeTiff(path, spec);
    for (const bool read : {false, true}) {
        const DataFileError error = dataFileError([&] {
            if (read) {
                (void)readVolumeChannel(path);
            } else {
                (void)inspectVolume(path);
            }
        });
        EXPECT_EQ(error.file(), path.string());
        EXPECT_EQ(error.where(), "page 2");
        EXPECT_TRUE(contains(error.why(), "7x6")) << error.what();
    }
}

TEST(VolumeFileTest, UnsupportedSampleFormatsAreRejected) {
    const ScratchDir scratch;
    struct Case {
        int bits;
        int format;
        const char* says;
    };
    const Case cases[] = {{1, SAMPLEFORMAT_UINT, "1-bit unsigned"},
                          {32, SAMPLEFORMAT_UINT, "32-bit unsigned"},
                          {32, SAMPLEFORMAT_INT, "32-bit signed"},
                          {64, SAMPLEFORMAT_IEEEFP, "64-bit float"},
                          {64, SAMPLEFORMAT_COMPLEXIEEEFP, "64-bit complex float"}};
    for (const Case& test : cases) {
        TiffSpec spec;
        spec.bits = test.bits;
        spec.sampleFormat = test.format;
        spec.width = 16;
        spec.value = [](int, int, int, int) {
            return 0.0;
        };
        const auto path = scratch.path() /
                          (std::to_string(test.bits) + "-" + std::to_string(test.format) + ".tif");
        writeTiff(path, spec);
        const DataFileError error = dataFileError([&] { (void)inspectVolume(path); });
        EXPECT_EQ(error.where(), "page 0");
        EXPECT_TRUE(contains(error.why(), test.says)) << error.what();
    }
}

TEST(VolumeFileTest, HeaderClaimingHugeDimensionsIsRejectedBeforeAllocating) {
    const ScratchDir scratch;
    struct Case {
        std::uint32_t side;
        int samples;
        const char* says;
    };
    // One deflate strip of 16 bytes claiming side x side pixels of `samples`
    // uint16 samples: 7.2 GB, past Marion's voxel limit, or 100 MB in a
    // corrupt SamplesPerPixel.
    const Case cases[] = {
        {60000, 1, "more than"}, {70000, 1, "volume limit"}, {100, 5000, "more than"}};
    for (const Case& test : cases) {
        const std::uint32_t side = test.side;
        const auto path = scratch.path() / ("huge" + std::to_string(side) + ".tif");
        TIFF* tiff = TIFFOpen(path.c_str(), "w");
        ASSERT_NE(tiff, nullptr);
        const auto set = &::TIFFSetField;
        set(tiff, TIFFTAG_IMAGEWIDTH, side);
        set(tiff, TIFFTAG_IMAGELENGTH, side);
        set(tiff, TIFFTAG_BITSPERSAMPLE, 16);
        set(tiff, TIFFTAG_SAMPLESPERPIXEL, test.samples);
        set(tiff, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
        set(tiff, TIFFTAG_COMPRESSION, COMPRESSION_ADOBE_DEFLATE);
        set(tiff, TIFFTAG_ROWSPERSTRIP, side);
        std::array<std::uint8_t, 16> junk{};
        ASSERT_EQ(TIFFWriteRawStrip(tiff, 0, junk.data(), junk.size()), 16);
        TIFFClose(tiff);
        ASSERT_LT(std::filesystem::file_size(path),
                  20000u); // BitsPerSample has one entry per sample
        const DataFileError error = dataFileError([&] { (void)readVolumeChannel(path); });
        EXPECT_EQ(error.file(), path.string());
        EXPECT_EQ(error.where(), "header");
        EXPECT_TRUE(contains(error.why(), test.says)) << error.what();
        if (std::string_view(test.says) == "volume limit") {
            // Said when the file is inspected too, not only when it is read
            // (the TIFF fuzzer found inspectVolume describing such a file).
            const DataFileError inspected = dataFileError([&] { (void)inspectVolume(path); });
            EXPECT_EQ(inspected.where(), "header");
            EXPECT_TRUE(contains(inspected.why(), "volume limit")) << inspected.what();
        }
    }
}

TEST(VolumeFileTest, NotATiffAndMissingFiles) {
    const ScratchDir scratch;
    const auto text = scratch.write("notes.tif", "these are not the pixels you are looking for");
    const DataFileError error = dataFileError([&] { (void)inspectVolume(text); });
    EXPECT_EQ(error.file(), text.string());
    EXPECT_EQ(error.where(), "header");
    EXPECT_THROW((void)readVolumeChannel(scratch.path() / "absent.tif"), IoError);
}

// ---- Real data (../shared/data), skipped when absent ------------------------

TEST(VolumeFileTest, AllenCell06OmeTiff) {
    MARION_REQUIRE_SHARED_DATA(path, "allen-hipsc-cell06/cell06.ome.tif");
    const VolumeFileInfo info = inspectVolume(path);
    EXPECT_EQ(info.format, "ome-tiff");
    EXPECT_EQ(info.dims, glm::ivec3(1024, 1024, 58));
    EXPECT_EQ(info.channels, 5);
    EXPECT_EQ(info.type, VoxelType::UInt8);
    EXPECT_EQ(info.channelNames,
              (std::vector<std::string>{"membrane_mask", "nucleus_mask", "mitochondria",
                                        "nucleus_dna", "microtubules"}));
    ASSERT_TRUE(info.voxelSizeUm.has_value());
    EXPECT_FLOAT_EQ(info.voxelSizeUm->x, 0.0541f);
    EXPECT_FLOAT_EQ(info.voxelSizeUm->y, 0.0541f);
    EXPECT_FLOAT_EQ(info.voxelSizeUm->z, 0.29f);

    const std::array<int, 2> masks = {0, 1};
    const std::vector<Volume> volumes = readVolumeChannels(path, masks);
    ASSERT_EQ(volumes.size(), 2u);
    EXPECT_EQ(volumes[0].name(), "membrane_mask");
    EXPECT_EQ(volumes[0].dims(), info.dims);
    // Binary masks; the nucleus lies inside the cell.
    const ValueRange range = volumes[0].valueRange();
    EXPECT_EQ(range.min, 0.0);
    EXPECT_EQ(range.max, 255.0);
    std::size_t cell = 0;
    std::size_t nucleusOutside = 0;
    const auto& membrane = volumes[0].voxels<std::uint8_t>();
    const auto& nucleus = volumes[1].voxels<std::uint8_t>();
    for (std::size_t i = 0; i < membrane.size(); ++i) {
        cell += membrane[i] != 0 ? 1u : 0u;
        nucleusOutside += nucleus[i] != 0 && membrane[i] == 0 ? 1u : 0u;
    }
    EXPECT_GT(cell, 100000u);
    EXPECT_LT(nucleusOutside, cell / 100);
}

TEST(VolumeFileTest, AllenLabelVolumeIsLzwUint16) {
    MARION_REQUIRE_SHARED_DATA(path, "allen-aicsimage-labels/input_1_cellWholeIndex.tiff");
    const VolumeFileInfo info = inspectVolume(path);
    EXPECT_EQ(info.format, "tiff");
    EXPECT_EQ(info.dims, glm::ivec3(1024, 1024, 76));
    EXPECT_EQ(info.type, VoxelType::UInt16);
    EXPECT_EQ(info.channels, 1);
    const Volume labels = readVolumeChannel(path);
    const ValueRange range = labels.valueRange();
    EXPECT_EQ(range.min, 0.0);  // background
    EXPECT_GE(range.max, 30.0); // 30 cells in the field of view
}

TEST(VolumeFileTest, MitoGraphStackHasNoVoxelSizeInItsTags) {
    // MitoGraph's 0.056 x 0.056 x 0.2 µm comes from its command line: the
    // file's ImageJ description has no unit and no spacing, and it has no
    // resolution tags, so the size is unknown.
    MARION_REQUIRE_SHARED_DATA(path, "mitograph-samples/020714_1_61.tif");
    const VolumeFileInfo info = inspectVolume(path);
    EXPECT_EQ(info.format, "imagej-tiff");
    EXPECT_EQ(info.dims, glm::ivec3(130, 130, 44));
    EXPECT_EQ(info.type, VoxelType::UInt16);
    EXPECT_FALSE(info.voxelSizeUm.has_value());
    const Volume volume = readVolumeChannel(path); // big-endian BigTIFF
    const ValueRange range = volume.valueRange();
    // The description's min=1858 max=4379 are ImageJ's display range of the data.
    EXPECT_GE(range.max, 4379.0);
    EXPECT_GT(range.min, 0.0);
}

} // namespace
} // namespace marion
