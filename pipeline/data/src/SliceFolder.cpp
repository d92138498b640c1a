#include "SliceFolder.h"
#include "TiffReader.h"
#include "VoxelRows.h"

#include <marion/core/Error.h>
#include <marion/core/FileIo.h>

#include <png.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <optional>
#include <string_view>

namespace marion::detail {
namespace {

// Fiji's image sequence order: digit runs compare as numbers (z2 < z10),
// everything else byte by byte; names equal that way fall back to plain order.
bool naturalLess(const std::string& a, const std::string& b) {
    const auto isDigit = [](char c) {
        return std::isdigit(static_cast<unsigned char>(c)) != 0;
    };
    std::size_t i = 0;
    std::size_t j = 0;
    while (i < a.size() && j < b.size()) {
        if (isDigit(a[i]) && isDigit(b[j])) {
            std::size_t endA = i;
            std::size_t endB = j;
            while (endA < a.size() && isDigit(a[endA])) {
                ++endA;
            }
            while (endB < b.size() && isDigit(b[endB])) {
                ++endB;
            }
            // Compare without leading zeros, by length then digits: no overflow.
            std::string_view numberA = std::string_view(a).substr(i, endA - i);
            std::string_view numberB = std::string_view(b).substr(j, endB - j);
            numberA.remove_prefix(std::min(numberA.find_first_not_of('0'), numberA.size()));
            numberB.remove_prefix(std::min(numberB.find_first_not_of('0'), numberB.size()));
            if (numberA.size() != numberB.size()) {
                return numberA.size() < numberB.size();
            }
            if (numberA != numberB) {
                return numberA < numberB;
            }
            i = endA;
            j = endB;
            continue;
        }
        if (a[i] != b[j]) {
            return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
        }
        ++i;
        ++j;
    }
    if ((i < a.size()) != (j < b.size())) {
        return j < b.size();
    }
    return a < b;
}

std::string lowercaseExtension(const std::filesystem::path& file) {
    std::string extension = file.extension().string();
    for (char& c : extension) {
        c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    }
    return extension;
}

bool isPng(const std::filesystem::path& file) {
    return lowercaseExtension(file) == ".png";
}

// Regular .png/.tif/.tiff files of the folder in slice order; sub-folders
// (such as a "filtered/" beside the slices) and hidden files are not slices.
std::vector<std::filesystem::path> listSlices(const std::filesystem::path& folder) {
    std::error_code error;
    std::filesystem::directory_iterator entries(folder, error);
    if (error) {
        throw IoError("cannot list " + folder.string() + ": " + error.message());
    }
    std::vector<std::filesystem::path> slices;
    for (const std::filesystem::directory_entry& entry : entries) {
        const std::string name = entry.path().filename().string();
        const std::string extension = lowercaseExtension(entry.path());
        if (name.starts_with('.') ||
            (extension != ".png" && extension != ".tif" && extension != ".tiff")) {
            continue;
        }
        if (entry.is_regular_file(error)) {
            slices.push_back(entry.path());
        }
    }
    if (slices.empty()) {
        throw DataFileError(folder.string(), "folder", "holds no .png, .tif or .tiff slices");
    }
    std::sort(slices.begin(), slices.end(),
              [](const std::filesystem::path& a, const std::filesystem::path& b) {
                  return naturalLess(a.filename().string(), b.filename().string());
              });
    return slices;
}

// ---- PNG chunks (ISO/IEC 15948, section 5) ---------------------------------

constexpr std::array<std::uint8_t, 8> PNG_SIGNATURE = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
constexpr std::uint32_t MAX_CHUNK_LENGTH = 0x7FFFFFFF;

std::uint32_t bigEndian32(const std::uint8_t* bytes) {
    return (std::uint32_t{bytes[0]} << 24) | (std::uint32_t{bytes[1]} << 16) |
           (std::uint32_t{bytes[2]} << 8) | std::uint32_t{bytes[3]};
}

struct PngHeader {
    std::uint32_t width = 0;
    std::uint32_t height = 0;
    int bitDepth = 0;
    int colourType = 0;
    bool greyPalette = false;
    bool transparency = false; // a tRNS chunk
};

// Reads `size` bytes at `offset` into `out`; false past the end.
using ByteSource = std::function<bool(std::uint64_t offset, std::size_t size, std::uint8_t* out)>;

// Calls chunk(type, dataOffset, length) for each chunk until it returns false
// or IEND; throws DataFileError naming the byte where the structure breaks.
void walkChunks(const ByteSource& read, const std::string& file,
                const std::function<bool(std::string_view, std::uint64_t, std::uint32_t)>& chunk) {
    std::array<std::uint8_t, 8> head{};
    if (!read(0, head.size(), head.data()) || head != PNG_SIGNATURE) {
        throw DataFileError(file, "byte 0", "is not a PNG file (no PNG signature)");
    }
    std::uint64_t offset = 8;
    while (true) {
        if (!read(offset, head.size(), head.data())) {
            throw DataFileError(file, "byte " + std::to_string(offset),
                                "the file ends inside the chunk list (truncated)");
        }
        const std::uint32_t length = bigEndian32(head.data());
        const std::string_view type(reinterpret_cast<const char*>(head.data() + 4), 4);
        if (length > MAX_CHUNK_LENGTH) {
            throw DataFileError(file, "byte " + std::to_string(offset),
                                "chunk length " + std::to_string(length) + " exceeds 2^31 - 1");
        }
        if (!chunk(type, offset + 8, length) || type == "IEND") {
            return;
        }
        offset += std::uint64_t{12} + length;
    }
}

PngHeader readPngHeader(const ByteSource& read, const std::string& file) {
    PngHeader header;
    bool first = true;
    walkChunks(read, file, [&](std::string_view type, std::uint64_t at, std::uint32_t length) {
        const std::string where = "byte " + std::to_string(at - 8);
        if (first != (type == "IHDR")) {
            throw DataFileError(file, where, "IHDR is not the first chunk");
        }
        first = false;
        if (type == "IHDR") {
            std::array<std::uint8_t, 13> ihdr{};
            if (length != ihdr.size() || !read(at, ihdr.size(), ihdr.data())) {
                throw DataFileError(file, where, "IHDR is truncated or not 13 bytes");
            }
            header.width = bigEndian32(ihdr.data());
            header.height = bigEndian32(ihdr.data() + 4);
            header.bitDepth = ihdr[8];
            header.colourType = ihdr[9];
        } else if (type == "PLTE") {
            std::array<std::uint8_t, 768> palette{};
            if (length % 3 != 0 || length > palette.size() || !read(at, length, palette.data())) {
                throw DataFileError(file, where, "PLTE is truncated or not 1..256 RGB entries");
            }
            header.greyPalette = true;
            for (std::size_t i = 0; i < length; i += 3) {
                header.greyPalette = header.greyPalette && palette[i] == palette[i + 1] &&
                                     palette[i] == palette[i + 2];
            }
        } else if (type == "tRNS") {
            header.transparency = true;
        }
        return type != "IDAT";
    });
    constexpr std::uint32_t MAX_SIDE = 0x7FFFFFFF;
    const int depth = header.bitDepth;
    const bool validDepth =
        (header.colourType == 0 &&
         (depth == 1 || depth == 2 || depth == 4 || depth == 8 || depth == 16)) ||
        (header.colourType == 3 && depth <= 8 && (depth & (depth - 1)) == 0 && depth > 0) ||
        ((header.colourType == 2 || header.colourType == 4 || header.colourType == 6) &&
         (depth == 8 || depth == 16));
    if (header.width == 0 || header.height == 0 || header.width > MAX_SIDE ||
        header.height > MAX_SIDE || !validDepth) {
        throw DataFileError(file, "byte 8",
                            "IHDR describes " + std::to_string(header.width) + "x" +
                                std::to_string(header.height) + " pixels of colour type " +
                                std::to_string(header.colourType) + " at " + std::to_string(depth) +
                                " bits, not a valid PNG image");
    }
    return header;
}

// ---- Slices -----------------------------------------------------------------

// What a slice holds and how its pixels are decoded.
struct SliceFormat {
    std::uint32_t width = 0;
    std::uint32_t height = 0;
    VoxelType type = VoxelType::UInt8;
    int channels = 1;
    // PNG: the libpng simplified-API format to decode to and its components per pixel.
    std::uint32_t pngFormat = 0;
    int pngComponents = 1;
    // TIFF: the page layout.
    std::optional<TiffPageLayout> tiff;

    [[nodiscard]] bool sameVolumeAs(const SliceFormat& other) const {
        return width == other.width && height == other.height && type == other.type &&
               channels == other.channels;
    }
    [[nodiscard]] std::string describe() const {
        return std::to_string(width) + "x" + std::to_string(height) + " " + voxelTypeName(type) +
               " with " + std::to_string(channels) + (channels == 1 ? " channel" : " channels");
    }
};

SliceFormat pngFormat(const PngHeader& header, const std::string& file) {
    SliceFormat format;
    format.width = header.width;
    format.height = header.height;
    const bool sixteen = header.bitDepth == 16;
    format.type = sixteen ? VoxelType::UInt16 : VoxelType::UInt8;
    const bool alpha = header.transparency || header.colourType == 4 || header.colourType == 6;
    if (sixteen && alpha) {
        // The simplified API premultiplies 16-bit (linear) output by alpha,
        // which would change the stored values.
        throw DataFileError(file, "byte 8",
                            "16-bit PNG with transparency: Marion cannot read its values "
                            "unaltered; save the slices without alpha");
    }
    const bool colour = header.colourType == 2 || header.colourType == 6 ||
                        (header.colourType == 3 && !header.greyPalette);
    format.channels = colour ? 3 : 1;
    // Palette images decode to their colours; a grey palette's R is the value.
    const bool rgb = colour || header.colourType == 3;
    if (rgb) {
        format.pngFormat = alpha ? PNG_FORMAT_RGBA : PNG_FORMAT_RGB;
        format.pngComponents = alpha ? 4 : 3;
    } else {
        format.pngFormat = alpha ? PNG_FORMAT_GA : PNG_FORMAT_GRAY;
        format.pngComponents = alpha ? 2 : 1;
    }
    if (sixteen) {
        format.pngFormat |= PNG_FORMAT_FLAG_LINEAR;
    }
    return format;
}

std::uint64_t fileSizeOf(const std::filesystem::path& file) {
    std::error_code error;
    const std::uintmax_t size = std::filesystem::file_size(file, error);
    if (error) {
        throw IoError("cannot read " + file.string() + ": " + error.message());
    }
    return size;
}

// The format of one slice file, from its header only.
SliceFormat readSliceFormat(const std::filesystem::path& file) {
    const std::string name = file.string();
    if (!isPng(file)) {
        TiffFile tiff(file);
        const int pages = tiff.pageCount();
        if (pages != 1) {
            throw DataFileError(name, "page 1",
                                "a slice file must hold one page; this one has " +
                                    std::to_string(pages));
        }
        tiff.selectPage(0);
        SliceFormat format;
        format.tiff = readPageLayout(tiff, 0);
        format.width = format.tiff->width;
        format.height = format.tiff->height;
        format.type = format.tiff->voxelType();
        format.channels = format.tiff->samples;
        checkPlausibleSize(tiff, *format.tiff,
                           static_cast<double>(format.width) * format.height * format.channels);
        return format;
    }
    std::ifstream in(file, std::ios::binary);
    if (!in) {
        throw IoError("cannot open " + name + ": " + std::strerror(errno));
    }
    const ByteSource read = [&in](std::uint64_t offset, std::size_t size, std::uint8_t* out) {
        in.clear();
        in.seekg(static_cast<std::streamoff>(offset));
        in.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(size));
        return in.gcount() == static_cast<std::streamsize>(size);
    };
    const PngHeader header = readPngHeader(read, name);
    const SliceFormat format = pngFormat(header, name);
    // The filtered rows that IDAT's deflate stream decodes to; deflate expands
    // at most 1032:1, so a header claiming more is corrupt.
    // (In double: products of header fields must not wrap around.)
    constexpr std::array<double, 7> SAMPLES_PER_PIXEL = {1, 0, 3, 1, 2, 0, 4};
    const double rowBytes = std::ceil(
        static_cast<double>(header.width) *
        SAMPLES_PER_PIXEL[static_cast<std::size_t>(header.colourType)] * header.bitDepth / 8.0);
    const double stored = header.height * (1 + rowBytes);
    if (stored > static_cast<double>(fileSizeOf(file)) * 1032 + (64 << 10)) {
        throw DataFileError(name, "byte 8",
                            "IHDR claims " + std::to_string(format.width) + "x" +
                                std::to_string(format.height) +
                                " pixels, more than the file's compressed data can hold");
    }
    return format;
}

// The PNG without its colour-space chunks: libpng's simplified API converts
// values between the file's gamma and the output's (sRGB for 8-bit, linear for
// 16-bit), but slices hold measurements and masks, which must read as stored.
// Without gAMA/sRGB/iCCP/cHRM it assumes exactly those encodings, so no
// conversion happens.
std::vector<std::uint8_t> withoutColourSpace(const std::vector<std::uint8_t>& png,
                                             const std::string& file) {
    const ByteSource read = [&png](std::uint64_t offset, std::size_t size, std::uint8_t* out) {
        if (offset > png.size() || size > png.size() - offset) {
            return false;
        }
        std::memcpy(out, png.data() + offset, size);
        return true;
    };
    std::vector<std::uint8_t> kept(PNG_SIGNATURE.begin(), PNG_SIGNATURE.end());
    walkChunks(read, file, [&](std::string_view type, std::uint64_t at, std::uint32_t length) {
        const std::uint64_t start = at - 8;
        const std::uint64_t end = at + length + 4;
        if (end > png.size()) {
            throw DataFileError(file, "byte " + std::to_string(start),
                                std::string(type) + " chunk runs past the end of the file");
        }
        if (type != "gAMA" && type != "sRGB" && type != "iCCP" && type != "cHRM") {
            kept.insert(kept.end(), png.begin() + static_cast<std::ptrdiff_t>(start),
                        png.begin() + static_cast<std::ptrdiff_t>(end));
        }
        return true;
    });
    return kept;
}

// Frees libpng's read state however the decoding ends.
struct PngImage {
    png_image image{};
    PngImage() { image.version = PNG_IMAGE_VERSION; }
    ~PngImage() { png_image_free(&image); }
    PngImage(const PngImage&) = delete;
    PngImage& operator=(const PngImage&) = delete;
    PngImage(PngImage&&) = delete;
    PngImage& operator=(PngImage&&) = delete;
};

void decodePngSlice(const std::filesystem::path& file, const SliceFormat& format, int z,
                    std::span<const SliceTarget> targets) {
    const std::string name = file.string();
    const std::vector<std::uint8_t> png = withoutColourSpace(readFileBytes(file), name);
    PngImage decoder;
    png_image& image = decoder.image;
    if (png_image_begin_read_from_memory(&image, png.data(), png.size()) == 0) {
        throw DataFileError(name, "header", std::string("libpng: ") + image.message);
    }
    if (image.width != format.width || image.height != format.height) {
        throw DataFileError(name, "header", "changed while the folder was read");
    }
    image.format = format.pngFormat;
    const std::size_t sampleBytes = format.type == VoxelType::UInt16 ? 2 : 1;
    const std::size_t rowSamples =
        std::size_t{format.width} * static_cast<std::size_t>(format.pngComponents);
    std::vector<std::uint8_t> pixels(rowSamples * format.height * sampleBytes);
    if (png_image_finish_read(&image, nullptr, pixels.data(), static_cast<png_int_32>(rowSamples),
                              nullptr) == 0) {
        throw DataFileError(name, "image data", std::string("libpng: ") + image.message);
    }
    const RowWriter write = rowWriter(sampleBytes == 2 ? SampleKind::UInt16 : SampleKind::UInt8);
    for (const SliceTarget& target : targets) {
        for (std::uint32_t y = 0; y < format.height; ++y) {
            write(pixels.data() +
                      (y * rowSamples + static_cast<std::size_t>(target.sample)) * sampleBytes,
                  static_cast<std::size_t>(format.pngComponents), format.width, *target.volume,
                  target.volume->index(0, static_cast<int>(y), z));
        }
    }
}

struct SliceStack {
    std::vector<std::filesystem::path> files;
    std::vector<SliceFormat> formats; // one per file: PNG and TIFF slices may mix
    VolumeFileInfo info;
};

SliceStack readSliceStack(const std::filesystem::path& folder) {
    SliceStack stack;
    stack.files = listSlices(folder);
    if (stack.files.size() > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
        throw DataFileError(folder.string(), "folder", "holds too many slices");
    }
    for (const std::filesystem::path& file : stack.files) {
        stack.formats.push_back(readSliceFormat(file));
        const SliceFormat& first = stack.formats.front();
        if (!stack.formats.back().sameVolumeAs(first)) {
            throw DataFileError(file.string(), "header",
                                "is " + stack.formats.back().describe() + " but " +
                                    stack.files.front().filename().string() + " is " +
                                    first.describe());
        }
    }
    const SliceFormat& format = stack.formats.front();
    const int depth = static_cast<int>(stack.files.size());
    if (static_cast<double>(format.width) * format.height * depth >
        static_cast<double>(Volume::MAX_VOXELS)) {
        throw DataFileError(folder.string(), "folder", "its slices exceed Marion's volume limit");
    }
    stack.info.dims =
        glm::ivec3(static_cast<int>(format.width), static_cast<int>(format.height), depth);
    stack.info.channels = format.channels;
    stack.info.type = format.type;
    stack.info.channelNames.assign(static_cast<std::size_t>(format.channels), "");
    stack.info.format = "slices";
    return stack;
}

} // namespace

VolumeFileInfo inspectSliceFolder(const std::filesystem::path& path) {
    return readSliceStack(path).info;
}

std::vector<Volume> readSliceFolderChannels(const std::filesystem::path& path,
                                            std::span<const int> channels) {
    const SliceStack stack = readSliceStack(path);
    const VolumeFileInfo& info = stack.info;
    for (const int channel : channels) {
        if (channel < 0 || channel >= info.channels) {
            throw DataFileError(path.string(), "channel " + std::to_string(channel),
                                "out of range: the slices have " + std::to_string(info.channels) +
                                    (info.channels == 1 ? " channel" : " channels"));
        }
    }
    std::vector<Volume> volumes;
    if (channels.empty()) {
        return volumes;
    }
    volumes.reserve(channels.size());
    for (std::size_t i = 0; i < channels.size(); ++i) {
        volumes.emplace_back(info.dims, info.type);
    }
    std::vector<SliceTarget> targets(channels.size());
    for (int z = 0; z < info.dims.z; ++z) {
        for (std::size_t i = 0; i < channels.size(); ++i) {
            targets[i] = SliceTarget{channels[i], z, &volumes[i]};
        }
        const std::filesystem::path& file = stack.files[static_cast<std::size_t>(z)];
        const SliceFormat& format = stack.formats[static_cast<std::size_t>(z)];
        if (!format.tiff) {
            decodePngSlice(file, format, z, targets);
            continue;
        }
        TiffFile tiff(file);
        tiff.selectPage(0);
        const TiffPageLayout layout = readPageLayout(tiff, 0);
        if (!layout.stacksWith(*format.tiff)) {
            throw DataFileError(tiff.name(), "page 0", "changed while the folder was read");
        }
        decodePage(tiff, layout, 0, targets);
    }
    return volumes;
}

} // namespace marion::detail
