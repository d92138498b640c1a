// Folders of slice images (one PNG or TIFF per z), written at run time with
// libpng and libtiff (VolumeTestFiles.h).

#include "TestSupport.h"
#include "VolumeTestFiles.h"

#include <marion/codec/ImageCodec.h>
#include <marion/core/Error.h>
#include <marion/core/Image.h>
#include <marion/data/VolumeFile.h>

#include <gtest/gtest.h>

#include <array>

namespace marion {
namespace {

using test::ScratchDir;

bool contains(const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos;
}

template <class F> DataFileError dataFileError(F&& read) {
    try {
        read();
    } catch (const DataFileError& error) {
        return error;
    }
    ADD_FAILURE() << "no DataFileError was thrown";
    return DataFileError("", "", "");
}

// A grey 8-bit PNG whose pixel (x, y) is (base + x + 2 y) mod 256.
void writeGrey(const std::filesystem::path& path, int width, int height, int base) {
    std::vector<std::uint8_t> pixels(static_cast<std::size_t>(width * height));
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            pixels[static_cast<std::size_t>(y * width + x)] =
                static_cast<std::uint8_t>((base + x + 2 * y) % 256);
        }
    }
    test::writePng(path, width, height, PNG_FORMAT_GRAY, pixels.data());
}

TEST(VolumeSliceFolderTest, GreyPngSlicesInNaturalOrder) {
    const ScratchDir scratch;
    const auto folder = scratch.path() / "stack";
    std::filesystem::create_directories(folder / "filtered");
    // Names sort z1 < z2 < z10 numerically (byte order would put z10 first).
    writeGrey(folder / "z10.png", 9, 5, 200);
    writeGrey(folder / "z2.png", 9, 5, 100);
    writeGrey(folder / "z1.png", 9, 5, 0);
    // Not slices: a sub-folder of other images, a hidden file, a text file.
    writeGrey(folder / "filtered" / "0000.png", 4, 4, 0);
    writeGrey(folder / ".z3.png", 4, 4, 0);
    scratch.write("stack/notes.txt", "acquired on Tuesday");

    const VolumeFileInfo info = inspectVolume(folder);
    EXPECT_EQ(info.format, "slices");
    EXPECT_EQ(info.dims, glm::ivec3(9, 5, 3));
    EXPECT_EQ(info.channels, 1);
    EXPECT_EQ(info.type, VoxelType::UInt8);
    EXPECT_FALSE(info.voxelSizeUm.has_value());
    const Volume volume = readVolumeChannel(folder);
    EXPECT_EQ(volume.voxelSizeUm(), glm::vec3(1.0f));
    const std::array<int, 3> bases = {0, 100, 200};
    for (int z = 0; z < 3; ++z) {
        for (int y = 0; y < 5; ++y) {
            for (int x = 0; x < 9; ++x) {
                ASSERT_EQ(
                    volume.valueAt(x, y, z),
                    static_cast<float>((bases[static_cast<std::size_t>(z)] + x + 2 * y) % 256))
                    << x << ", " << y << ", " << z;
            }
        }
    }
}

TEST(VolumeSliceFolderTest, SixteenBitPngSlicesKeepTheFullRange) {
    const ScratchDir scratch;
    constexpr int W = 7;
    constexpr int H = 3;
    for (int z = 0; z < 2; ++z) {
        std::vector<std::uint16_t> pixels(W * H);
        for (std::size_t i = 0; i < pixels.size(); ++i) {
            pixels[i] =
                static_cast<std::uint16_t>((i * 9973 + static_cast<std::size_t>(z) * 31) % 65536);
        }
        pixels[0] = 0;
        pixels[W * H - 1] = 65535;
        test::writePng(scratch.path() / ("s" + std::to_string(z) + ".png"), W, H,
                       PNG_FORMAT_LINEAR_Y, pixels.data());
    }
    const VolumeFileInfo info = inspectVolume(scratch.path());
    EXPECT_EQ(info.type, VoxelType::UInt16);
    const Volume volume = readVolumeChannel(scratch.path());
    for (int z = 0; z < 2; ++z) {
        EXPECT_EQ(volume.valueAt(0, 0, z), 0.0f);
        EXPECT_EQ(volume.valueAt(W - 1, H - 1, z), 65535.0f);
        EXPECT_EQ(volume.valueAt(3, 1, z), static_cast<float>((10 * 9973 + z * 31) % 65536));
    }
}

TEST(VolumeSliceFolderTest, RgbAndRgbaSlicesHaveThreeChannels) {
    const ScratchDir scratch;
    for (const bool alpha : {false, true}) {
        const auto folder = scratch.path() / (alpha ? "rgba" : "rgb");
        std::filesystem::create_directories(folder);
        const int components = alpha ? 4 : 3;
        for (int z = 0; z < 2; ++z) {
            std::vector<std::uint8_t> pixels(static_cast<std::size_t>(6 * 4 * components));
            for (std::size_t i = 0; i < pixels.size(); ++i) {
                const auto c = static_cast<int>(i % static_cast<std::size_t>(components));
                pixels[i] =
                    c == 3 ? 255 : static_cast<std::uint8_t>(i + static_cast<std::size_t>(z) * 80);
            }
            test::writePng(folder / ("slice" + std::to_string(z) + ".png"), 6, 4,
                           alpha ? PNG_FORMAT_RGBA : PNG_FORMAT_RGB, pixels.data());
        }
        SCOPED_TRACE(alpha ? "RGBA" : "RGB");
        EXPECT_EQ(inspectVolume(folder).channels, 3);
        const std::array<int, 3> channels = {2, 0, 1};
        const std::vector<Volume> volumes = readVolumeChannels(folder, channels);
        ASSERT_EQ(volumes.size(), 3u);
        for (std::size_t v = 0; v < 3; ++v) {
            const auto c = static_cast<std::size_t>(channels[v]);
            // Pixel (5, 3) of slice 1.
            const std::size_t i = (3 * 6 + 5) * static_cast<std::size_t>(components) + c;
            EXPECT_EQ(volumes[v].valueAt(5, 3, 1),
                      static_cast<float>(static_cast<std::uint8_t>(i + 80)));
        }
        EXPECT_EQ(dataFileError([&] { (void)readVolumeChannel(folder, 3); }).where(), "channel 3");
    }
}

TEST(VolumeSliceFolderTest, GreyPaletteSlicesAreOneChannelOfTheirColours) {
    const ScratchDir scratch;
    const std::array<std::uint8_t, 12> palette = {0,   0,   0,   85,  85,  85,
                                                  170, 170, 170, 255, 255, 255};
    std::vector<std::uint8_t> indices(16);
    for (std::size_t i = 0; i < indices.size(); ++i) {
        indices[i] = static_cast<std::uint8_t>(i % 4);
    }
    test::writePng(scratch.path() / "mask.png", 4, 4, PNG_FORMAT_RGB_COLORMAP, indices.data(),
                   palette.data(), 4);
    const VolumeFileInfo info = inspectVolume(scratch.path());
    EXPECT_EQ(info.channels, 1);
    const Volume volume = readVolumeChannel(scratch.path());
    EXPECT_EQ(volume.valueAt(0, 0, 0), 0.0f);
    EXPECT_EQ(volume.valueAt(1, 0, 0), 85.0f);
    EXPECT_EQ(volume.valueAt(3, 3, 0), 255.0f);
}

TEST(VolumeSliceFolderTest, GammaChunksDoNotAlterStoredValues) {
    // libpng's simplified API would convert a file marked linear (gAMA 1.0)
    // to sRGB on reading, turning 128 into about 188; slices read as stored.
    const ScratchDir scratch;
    std::vector<std::uint8_t> pixels(4 * 2, 128);
    pixels[1] = 7;
    const auto path = scratch.path() / "linear.png";
    test::writePng(path, 4, 2, PNG_FORMAT_GRAY, pixels.data());
    test::markPngLinear(path);
    const Image decoded = readImageFile(path); // core's decoder converts
    EXPECT_NE(decoded.view().pixel(0, 0)[0], 128);
    const Volume volume = readVolumeChannel(scratch.path());
    EXPECT_EQ(volume.valueAt(0, 0, 0), 128.0f);
    EXPECT_EQ(volume.valueAt(1, 0, 0), 7.0f);
}

TEST(VolumeSliceFolderTest, TiffSlicesAndMultiPageSliceFiles) {
    const ScratchDir scratch;
    test::TiffSpec spec;
    spec.bits = 16;
    spec.compression = COMPRESSION_LZW;
    for (int z = 0; z < 3; ++z) {
        spec.value = [z](int x, int y, int, int) {
            return 20000 * z + x + 10 * y;
        };
        test::writeTiff(scratch.path() / ("img_" + std::to_string(z + 8) + ".tif"), spec);
    }
    const VolumeFileInfo info = inspectVolume(scratch.path());
    EXPECT_EQ(info.dims, glm::ivec3(8, 6, 3));
    EXPECT_EQ(info.type, VoxelType::UInt16);
    const Volume volume = readVolumeChannel(scratch.path());
    EXPECT_EQ(volume.valueAt(7, 5, 2), 40057.0f); // img_10 sorts after img_9
    EXPECT_EQ(volume.valueAt(1, 2, 1), 20021.0f);

    spec.pages = 2;
    const auto stack = scratch.path() / "img_11.tif";
    test::writeTiff(stack, spec);
    const DataFileError error = dataFileError([&] { (void)inspectVolume(scratch.path()); });
    EXPECT_EQ(error.file(), stack.string());
    EXPECT_TRUE(contains(error.why(), "one page")) << error.what();
}

TEST(VolumeSliceFolderTest, OddSizedSliceIsNamed) {
    const ScratchDir scratch;
    writeGrey(scratch.path() / "s1.png", 8, 6, 0);
    writeGrey(scratch.path() / "s2.png", 8, 6, 0);
    writeGrey(scratch.path() / "s3.png", 7, 6, 0);
    writeGrey(scratch.path() / "s4.png", 8, 6, 0);
    for (const bool read : {false, true}) {
        const DataFileError error = dataFileError([&] {
            if (read) {
                (void)readVolumeChannel(scratch.path());
            } else {
                (void)inspectVolume(scratch.path());
            }
        });
        EXPECT_EQ(error.file(), (scratch.path() / "s3.png").string());
        EXPECT_TRUE(contains(error.why(), "7x6")) << error.what();
        EXPECT_TRUE(contains(error.why(), "s1.png")) << error.what();
    }
}

TEST(VolumeSliceFolderTest, EmptyFoldersAndBrokenSlices) {
    const ScratchDir scratch;
    const auto empty = scratch.path() / "empty";
    std::filesystem::create_directories(empty / "sub");
    scratch.write("empty/readme.txt", "no images here");
    const DataFileError none = dataFileError([&] { (void)inspectVolume(empty); });
    EXPECT_EQ(none.file(), empty.string());
    EXPECT_EQ(none.where(), "folder");

    const auto broken = scratch.path() / "broken";
    std::filesystem::create_directories(broken);
    writeGrey(broken / "a1.png", 64, 64, 0);
    writeGrey(broken / "a2.png", 64, 64, 0);
    // A slice cut short inside its image data.
    std::vector<std::uint8_t> bytes = test::fileBytes(broken / "a2.png");
    bytes.resize(bytes.size() - 30);
    test::writeBytes(broken / "a2.png", bytes);
    const DataFileError cut = dataFileError([&] { (void)readVolumeChannel(broken); });
    EXPECT_EQ(cut.file(), (broken / "a2.png").string());

    scratch.write("broken/a3.png", "not a png");
    const DataFileError text = dataFileError([&] { (void)inspectVolume(broken); });
    EXPECT_EQ(text.file(), (broken / "a3.png").string());
    EXPECT_EQ(text.where(), "byte 0");
}

// ---- Real data ----------------------------------------------------------------

TEST(VolumeSliceFolderTest, AllenCellSegmentationSlicesEqualTheOmeTiffChannel) {
    MARION_REQUIRE_SHARED_DATA(folder, "allen-hipsc-cell06/cell_seg");
    MARION_REQUIRE_SHARED_DATA(omeTiff, "allen-hipsc-cell06/cell06.ome.tif");
    const VolumeFileInfo info = inspectVolume(folder); // its filtered/ sub-folder is skipped
    EXPECT_EQ(info.format, "slices");
    EXPECT_EQ(info.dims, glm::ivec3(1024, 1024, 58));
    EXPECT_EQ(info.channels, 1); // grey-palette PNGs
    EXPECT_EQ(info.type, VoxelType::UInt8);
    // Two decoders, one data set: the 58 palette PNGs (sorted by name) hold
    // exactly the OME-TIFF's membrane_mask channel (deflate, XYCZT).
    const Volume slices = readVolumeChannel(folder);
    const Volume channel = readVolumeChannel(omeTiff, 0);
    EXPECT_TRUE(slices.voxels<std::uint8_t>() == channel.voxels<std::uint8_t>());
}

} // namespace
} // namespace marion
