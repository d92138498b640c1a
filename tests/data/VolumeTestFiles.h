#pragma once
// Writers of the TIFF and PNG inputs of the volume loader tests, made at run
// time with the real libtiff and libpng, so every layout, codec and byte order
// is what those libraries write.

#include <gtest/gtest.h>
#include <png.h>
#include <tiffio.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace marion::test {

struct TiffSpec {
    int width = 8;
    int height = 6;
    int pages = 1;
    int samples = 1;
    int bits = 8;
    int sampleFormat = SAMPLEFORMAT_UINT;
    int compression = COMPRESSION_NONE;
    int predictor = 0; // 0: none written
    bool separate = false;
    bool tiled = false;
    int tileWidth = 16;
    int tileHeight = 16;
    int rowsPerStrip = 2;
    bool bigTiff = false;
    bool bigEndian = false;
    std::string description; // page 0's ImageDescription; empty: none
    std::optional<double> xResolution;
    std::optional<double> yResolution;
    int resolutionUnit = RESUNIT_NONE;
    // Sample `sample` of pixel (x, y) of `page`, cast to the sample type.
    std::function<double(int x, int y, int page, int sample)> value = [](int x, int y, int page,
                                                                         int sample) {
        return x + 3 * y + 7 * page + 50 * sample;
    };
    // Width of page `page`, for files whose pages differ; nullptr: `width`.
    std::function<int(int page)> pageWidth;
};

inline void storeSample(std::uint8_t* out, const TiffSpec& spec, double value) {
    if (spec.sampleFormat == SAMPLEFORMAT_IEEEFP && spec.bits == 32) {
        const auto v = static_cast<float>(value);
        std::memcpy(out, &v, 4);
    } else if (spec.sampleFormat == SAMPLEFORMAT_IEEEFP && spec.bits == 64) {
        std::memcpy(out, &value, 8);
    } else if (spec.bits == 8) {
        *out = static_cast<std::uint8_t>(static_cast<std::int64_t>(value));
    } else if (spec.bits == 16) {
        const auto v = static_cast<std::uint16_t>(static_cast<std::int64_t>(value));
        std::memcpy(out, &v, 2);
    } else if (spec.bits == 32) {
        const auto v = static_cast<std::uint32_t>(static_cast<std::int64_t>(value));
        std::memcpy(out, &v, 4);
    }
}

// Writes `spec` to `path` with libtiff; fails the test on a libtiff error.
inline void writeTiff(const std::filesystem::path& path, const TiffSpec& spec) {
    std::string mode = "w";
    mode += spec.bigTiff ? "8" : "";
    mode += spec.bigEndian ? "b" : "l";
    TIFF* tiff = TIFFOpen(path.c_str(), mode.c_str());
    ASSERT_NE(tiff, nullptr) << "libtiff cannot create " << path;
    const auto set = &::TIFFSetField;
    for (int page = 0; page < spec.pages; ++page) {
        const int width = spec.pageWidth ? spec.pageWidth(page) : spec.width;
        const int height = spec.height;
        const auto u32 = [](int v) {
            return static_cast<std::uint32_t>(v);
        };
        set(tiff, TIFFTAG_IMAGEWIDTH, u32(width));
        set(tiff, TIFFTAG_IMAGELENGTH, u32(height));
        set(tiff, TIFFTAG_BITSPERSAMPLE, spec.bits);
        set(tiff, TIFFTAG_SAMPLESPERPIXEL, spec.samples);
        set(tiff, TIFFTAG_SAMPLEFORMAT, spec.sampleFormat);
        set(tiff, TIFFTAG_PLANARCONFIG,
            spec.separate ? PLANARCONFIG_SEPARATE : PLANARCONFIG_CONTIG);
        set(tiff, TIFFTAG_PHOTOMETRIC,
            spec.samples == 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK);
        set(tiff, TIFFTAG_COMPRESSION, spec.compression);
        if (spec.predictor != 0) {
            set(tiff, TIFFTAG_PREDICTOR, spec.predictor);
        }
        if (page == 0 && !spec.description.empty()) {
            set(tiff, TIFFTAG_IMAGEDESCRIPTION, spec.description.c_str());
        }
        if (spec.xResolution) {
            set(tiff, TIFFTAG_XRESOLUTION, *spec.xResolution);
            set(tiff, TIFFTAG_YRESOLUTION, spec.yResolution.value_or(*spec.xResolution));
            set(tiff, TIFFTAG_RESOLUTIONUNIT, spec.resolutionUnit);
        }
        if (spec.pages > 1) {
            set(tiff, TIFFTAG_SUBFILETYPE, FILETYPE_PAGE);
            set(tiff, TIFFTAG_PAGENUMBER, page, spec.pages);
        }
        const std::size_t bytes = static_cast<std::size_t>(spec.bits) / 8;
        const int planes = spec.separate ? spec.samples : 1;
        const int perPixel = spec.separate ? 1 : spec.samples;
        // The samples of one plane (all samples when contiguous) at (x, y).
        const auto fill = [&](std::uint8_t* out, int plane, int x, int y) {
            for (int s = 0; s < perPixel; ++s) {
                const int sample = spec.separate ? plane : s;
                storeSample(out + static_cast<std::size_t>(s) * bytes, spec,
                            spec.value(x, y, page, sample));
            }
        };
        const std::size_t pixelBytes = bytes * static_cast<std::size_t>(perPixel);
        if (spec.tiled) {
            set(tiff, TIFFTAG_TILEWIDTH, u32(spec.tileWidth));
            set(tiff, TIFFTAG_TILELENGTH, u32(spec.tileHeight));
            const int across = (width + spec.tileWidth - 1) / spec.tileWidth;
            const int down = (height + spec.tileHeight - 1) / spec.tileHeight;
            std::vector<std::uint8_t> tile(
                static_cast<std::size_t>(spec.tileWidth * spec.tileHeight) * pixelBytes);
            for (int plane = 0; plane < planes; ++plane) {
                for (int ty = 0; ty < down; ++ty) {
                    for (int tx = 0; tx < across; ++tx) {
                        std::fill(tile.begin(), tile.end(), std::uint8_t{0});
                        for (int y = 0; y < spec.tileHeight; ++y) {
                            for (int x = 0; x < spec.tileWidth; ++x) {
                                const int px = tx * spec.tileWidth + x;
                                const int py = ty * spec.tileHeight + y;
                                if (px < width && py < height) {
                                    fill(tile.data() +
                                             static_cast<std::size_t>(y * spec.tileWidth + x) *
                                                 pixelBytes,
                                         plane, px, py);
                                }
                            }
                        }
                        const auto index =
                            static_cast<std::uint32_t>((plane * down + ty) * across + tx);
                        ASSERT_GT(TIFFWriteEncodedTile(tiff, index, tile.data(),
                                                       static_cast<tmsize_t>(tile.size())),
                                  0);
                    }
                }
            }
        } else {
            set(tiff, TIFFTAG_ROWSPERSTRIP, u32(spec.rowsPerStrip));
            const int strips = (height + spec.rowsPerStrip - 1) / spec.rowsPerStrip;
            const std::size_t rowBytes = static_cast<std::size_t>(width) * pixelBytes;
            for (int plane = 0; plane < planes; ++plane) {
                for (int s = 0; s < strips; ++s) {
                    const int rows = std::min(spec.rowsPerStrip, height - s * spec.rowsPerStrip);
                    std::vector<std::uint8_t> strip(rowBytes * static_cast<std::size_t>(rows));
                    for (int y = 0; y < rows; ++y) {
                        for (int x = 0; x < width; ++x) {
                            fill(strip.data() + static_cast<std::size_t>(y) * rowBytes +
                                     static_cast<std::size_t>(x) * pixelBytes,
                                 plane, x, s * spec.rowsPerStrip + y);
                        }
                    }
                    const auto index = static_cast<std::uint32_t>(plane * strips + s);
                    ASSERT_GE(TIFFWriteEncodedStrip(tiff, index, strip.data(),
                                                    static_cast<tmsize_t>(strip.size())),
                              0);
                }
            }
        }
        ASSERT_EQ(TIFFWriteDirectory(tiff), 1);
    }
    TIFFClose(tiff);
}

// Offset in the file of strip (or tile) `strile` of page `page`.
inline std::uint64_t strileOffset(const std::filesystem::path& path, int page, int strile) {
    TIFF* tiff = TIFFOpen(path.c_str(), "r");
    if (tiff == nullptr) {
        throw std::runtime_error("libtiff cannot open " + path.string());
    }
    TIFFSetDirectory(tiff, static_cast<tdir_t>(page));
    const std::uint64_t offset = TIFFGetStrileOffset(tiff, static_cast<std::uint32_t>(strile));
    TIFFClose(tiff);
    return offset;
}

// Offset in the file of page `page`'s directory (IFD).
inline std::uint64_t directoryOffset(const std::filesystem::path& path, int page) {
    TIFF* tiff = TIFFOpen(path.c_str(), "r");
    if (tiff == nullptr) {
        throw std::runtime_error("libtiff cannot open " + path.string());
    }
    TIFFSetDirectory(tiff, static_cast<tdir_t>(page));
    const std::uint64_t offset = TIFFCurrentDirOffset(tiff);
    TIFFClose(tiff);
    return offset;
}

inline std::vector<std::uint8_t> fileBytes(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

inline void writeBytes(const std::filesystem::path& path, const std::vector<std::uint8_t>& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
}

// Writes a PNG with libpng's simplified API: `format` is a PNG_FORMAT_*,
// `pixels` its components row by row (uint8, or uint16 for linear formats).
inline void writePng(const std::filesystem::path& path, int width, int height, std::uint32_t format,
                     const void* pixels, const void* colormap = nullptr,
                     std::uint32_t colormapEntries = 0) {
    png_image image{};
    image.version = PNG_IMAGE_VERSION;
    image.width = static_cast<png_uint_32>(width);
    image.height = static_cast<png_uint_32>(height);
    image.format = format;
    image.colormap_entries = colormapEntries;
    const int ok = png_image_write_to_file(&image, path.c_str(), 0, pixels, 0, colormap);
    ASSERT_NE(ok, 0) << "libpng cannot write " << path << ": " << image.message;
}

// CRC-32 of PNG chunks (ISO 3309, as in the PNG specification's annex D).
inline std::uint32_t pngCrc(const std::uint8_t* data, std::size_t size) {
    std::uint32_t crc = 0xFFFFFFFFu;
    for (std::size_t i = 0; i < size; ++i) {
        crc ^= data[i];
        for (int k = 0; k < 8; ++k) {
            crc = (crc & 1u) != 0 ? 0xEDB88320u ^ (crc >> 1) : crc >> 1;
        }
    }
    return crc ^ 0xFFFFFFFFu;
}

// Replaces the colour-space chunks (sRGB, gAMA) of the PNG at `path` with one
// gAMA chunk saying the samples are linear (gamma 1.0).
inline void markPngLinear(const std::filesystem::path& path) {
    const std::vector<std::uint8_t> png = fileBytes(path);
    std::vector<std::uint8_t> out(png.begin(), png.begin() + 8);
    std::size_t at = 8;
    while (at + 12 <= png.size()) {
        const std::uint32_t length = (std::uint32_t{png[at]} << 24) |
                                     (std::uint32_t{png[at + 1]} << 16) |
                                     (std::uint32_t{png[at + 2]} << 8) | png[at + 3];
        const std::string type(reinterpret_cast<const char*>(&png[at + 4]), 4);
        const std::size_t end = at + 12 + length;
        if (type != "sRGB" && type != "gAMA") {
            out.insert(out.end(), png.begin() + static_cast<std::ptrdiff_t>(at),
                       png.begin() + static_cast<std::ptrdiff_t>(end));
        }
        if (type == "IHDR") {
            // gAMA holds gamma x 100000; 100000 is linear.
            std::array<std::uint8_t, 12> chunk = {0,   0,   0,    4,    'g',  'A',
                                                  'M', 'A', 0x00, 0x01, 0x86, 0xA0};
            const std::uint32_t crc = pngCrc(chunk.data() + 4, 8);
            out.insert(out.end(), chunk.begin(), chunk.end());
            for (int shift = 24; shift >= 0; shift -= 8) {
                out.push_back(static_cast<std::uint8_t>(crc >> shift));
            }
        }
        at = end;
    }
    writeBytes(path, out);
}

} // namespace marion::test
