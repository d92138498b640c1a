#include "OmeXml.h"
#include "TiffReader.h"

#include <marion/core/Error.h>

#include <spdlog/spdlog.h>
#include <tiffio.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <limits>
#include <map>
#include <optional>
#include <string_view>
#include <sys/stat.h>
#include <unistd.h>

namespace marion::detail {
namespace {

// No single allocation inside libtiff (tag arrays, strip buffers of a codec)
// above this: a corrupt count then fails instead of exhausting memory.
constexpr tmsize_t MAX_LIBTIFF_ALLOCATION = tmsize_t{1} << 30;
// Tiles are chosen by writers (typically 256 x 256); a larger one is corrupt.
constexpr double MAX_TILE_BYTES = 256.0 * (1 << 20);
// Messages kept per handle: a corrupt file can make libtiff report thousands.
constexpr std::size_t MAX_MESSAGE_BYTES = 2000;

std::string formatMessage(const char* module, const char* format, va_list arguments) {
    std::array<char, 512> text{};
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wformat-nonliteral" // libtiff hands over printf's format
#endif
    std::vsnprintf(text.data(), text.size(), format, arguments);
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
    std::string message = module != nullptr && *module != '\0' ? std::string(module) + ": " : "";
    return message + text.data();
}

int collectError(TIFF*, void* user, const char* module, const char* format, va_list arguments) {
    auto* file = static_cast<TiffFile*>(user);
    // libtiff often names the file as the module; the error names it already.
    if (module != nullptr && file->name() == module) {
        module = nullptr;
    }
    file->addMessage(formatMessage(module, format, arguments));
    return 1; // handled: libtiff does not call its global handler (stderr)
}

int logWarning(TIFF*, void* user, const char* module, const char* format, va_list arguments) {
    // Warnings are mostly private tags libtiff does not know (ImageJ's
    // 50838/50839, MetaMorph's): not worth a line unless debugging.
    spdlog::debug("{}: libtiff: {}", static_cast<TiffFile*>(user)->name(),
                  formatMessage(module, format, arguments));
    return 1;
}

std::string pageWhere(int page) {
    return "page " + std::to_string(page);
}

std::string shape(std::uint64_t x, std::uint64_t y) {
    return std::to_string(x) + "x" + std::to_string(y);
}

const char* kindName(SampleKind kind) {
    switch (kind) {
    case SampleKind::UInt8:
        return "uint8";
    case SampleKind::UInt16:
        return "uint16";
    case SampleKind::Int8:
        return "int8";
    case SampleKind::Int16:
        return "int16";
    case SampleKind::Float32:
        return "float32";
    }
    return "?";
}

std::optional<SampleKind> sampleKind(std::uint16_t format, std::uint16_t bits) {
    // SAMPLEFORMAT_VOID ("undefined") is read like unsigned, as libtiff's tools do.
    const bool isUnsigned = format == SAMPLEFORMAT_UINT || format == SAMPLEFORMAT_VOID;
    if (isUnsigned && bits == 8) {
        return SampleKind::UInt8;
    }
    if (isUnsigned && bits == 16) {
        return SampleKind::UInt16;
    }
    if (format == SAMPLEFORMAT_INT && bits == 8) {
        return SampleKind::Int8;
    }
    if (format == SAMPLEFORMAT_INT && bits == 16) {
        return SampleKind::Int16;
    }
    if (format == SAMPLEFORMAT_IEEEFP && bits == 32) {
        return SampleKind::Float32;
    }
    return std::nullopt;
}

std::string sampleFormatName(std::uint16_t format, std::uint16_t bits) {
    const std::string width = std::to_string(bits) + "-bit ";
    switch (format) {
    case SAMPLEFORMAT_UINT:
    case SAMPLEFORMAT_VOID:
        return width + "unsigned integer";
    case SAMPLEFORMAT_INT:
        return width + "signed integer";
    case SAMPLEFORMAT_IEEEFP:
        return width + "float";
    case SAMPLEFORMAT_COMPLEXINT:
        return width + "complex integer";
    case SAMPLEFORMAT_COMPLEXIEEEFP:
        return width + "complex float";
    default:
        return width + "sample format " + std::to_string(format);
    }
}

// The OME Pixels Type that names a sample kind.
std::optional<SampleKind> omeKind(std::string_view type) {
    if (type == "uint8") {
        return SampleKind::UInt8;
    }
    if (type == "uint16") {
        return SampleKind::UInt16;
    }
    if (type == "int8") {
        return SampleKind::Int8;
    }
    if (type == "int16") {
        return SampleKind::Int16;
    }
    if (type == "float") {
        return SampleKind::Float32;
    }
    return std::nullopt;
}

std::uint64_t maxExpansion(int compression) noexcept {
    switch (compression) {
    case COMPRESSION_NONE:
        return 1;
    case COMPRESSION_PACKBITS:
        return 64; // a 2-byte run code expands to at most 128 bytes
    case COMPRESSION_LZW:
        return 2731; // a 12-bit code stands for at most 4096 bytes
    case COMPRESSION_ADOBE_DEFLATE:
    case COMPRESSION_DEFLATE:
        return 1032; // deflate's limit (zlib technical details)
    default:
        return 32768; // zstd, LZMA, JPEG ...: generous
    }
}

bool finitePositive(double value) {
    return std::isfinite(value) && value > 0.0 && value < 1e30;
}

std::optional<float> resolutionTag(TIFF* tiff, ttag_t tag) {
    float pixelsPerUnit = 0.0f;
    // libtiff 4 returns the RATIONAL resolutions as float.
    if (TIFFGetField(tiff, tag, &pixelsPerUnit) != 1 ||
        !finitePositive(static_cast<double>(pixelsPerUnit))) {
        return std::nullopt;
    }
    return pixelsPerUnit;
}

// x and y from the file; z when it says, else x (an isotropic guess, logged).
std::optional<glm::vec3> voxelSize(std::optional<double> x, std::optional<double> y,
                                   std::optional<double> z, const std::string& file) {
    if (!x && !y) {
        return std::nullopt;
    }
    const double sizeX = x ? *x : *y;
    const double sizeY = y ? *y : *x;
    if (!z) {
        spdlog::info("{}: no z step in the metadata; taking it equal to x ({:.6g} um)", file,
                     sizeX);
    }
    const double sizeZ = z ? *z : sizeX;
    const glm::vec3 size(static_cast<float>(sizeX), static_cast<float>(sizeY),
                         static_cast<float>(sizeZ));
    // Normal positive floats only: a size that underflows to 0 is no size.
    const auto usable = [](float v) {
        return std::isnormal(v) && v > 0.0f;
    };
    if (!usable(size.x) || !usable(size.y) || !usable(size.z)) {
        spdlog::warn("{}: the metadata's voxel size is not usable; voxel size unknown", file);
        return std::nullopt;
    }
    return size;
}

// A page layout and the map from (channel page, z) to pages: enough to plan
// every read without touching pixels.
struct TiffVolumePlan {
    VolumeFileInfo info;
    TiffPageLayout layout;  // page 0's; every mapped page must stack with it
    std::vector<int> pages; // pages[(channel / samples) * dims.z + z]
};

void planOme(TiffFile& file, const OmePixels& ome, int pageCount, TiffVolumePlan& plan) {
    const TiffPageLayout& layout = plan.layout;
    if (ome.sizeX != layout.width || ome.sizeY != layout.height) {
        throw DataFileError(file.name(), "OME-XML",
                            "Pixels SizeX x SizeY = " +
                                shape(static_cast<std::uint64_t>(ome.sizeX),
                                      static_cast<std::uint64_t>(ome.sizeY)) +
                                " but page 0 is " + shape(layout.width, layout.height));
    }
    const std::optional<SampleKind> kind = omeKind(ome.type);
    if (kind != layout.kind) {
        throw DataFileError(file.name(), "OME-XML",
                            "Pixels Type=\"" + ome.type + "\" but page 0 stores " +
                                kindName(layout.kind) + " samples");
    }
    plan.pages = planeIfds(ome, layout.samples, pageCount, file.name());
    plan.info.format = "ome-tiff";
    plan.info.dims =
        glm::ivec3(static_cast<int>(layout.width), static_cast<int>(layout.height), ome.sizeZ);
    plan.info.channels = ome.sizeC;
    const auto channels = static_cast<std::size_t>(ome.sizeC);
    const auto samples = static_cast<std::size_t>(layout.samples);
    if (ome.channelNames.size() == channels) {
        plan.info.channelNames = ome.channelNames;
    } else if (ome.channelNames.size() * samples == channels) {
        // One Channel element per RGB page (Channel SamplesPerPixel = 3).
        for (std::size_t c = 0; c < channels; ++c) {
            plan.info.channelNames.push_back(ome.channelNames[c / samples]);
        }
    } else {
        plan.info.channelNames.assign(channels, "");
    }
    const auto& size = ome.physicalSizeUm;
    const auto widen = [](std::optional<float> v) -> std::optional<double> {
        return v ? std::optional<double>(static_cast<double>(*v)) : std::nullopt;
    };
    plan.info.voxelSizeUm = voxelSize(widen(size[0]), widen(size[1]), widen(size[2]), file.name());
    if (ome.sizeT > 1) {
        spdlog::warn("{}: {} time points; Marion reads time point 0 only", file.name(), ome.sizeT);
    }
    if (ome.imageCount > 1) {
        spdlog::warn("{}: {} OME images; Marion reads the first only", file.name(), ome.imageCount);
    }
}

// ImageJ's description: "key=value" lines (ij.io.FileSaver.getDescriptionString).
std::map<std::string, std::string, std::less<>> imageJFields(std::string_view description) {
    std::map<std::string, std::string, std::less<>> fields;
    while (!description.empty()) {
        const std::size_t end = description.find('\n');
        std::string_view line = description.substr(0, end);
        description =
            end == std::string_view::npos ? std::string_view() : description.substr(end + 1);
        if (!line.empty() && line.back() == '\r') {
            line.remove_suffix(1);
        }
        const std::size_t equals = line.find('=');
        if (equals != std::string_view::npos) {
            fields.emplace(line.substr(0, equals), line.substr(equals + 1));
        }
    }
    return fields;
}

int imageJCount(const std::map<std::string, std::string, std::less<>>& fields, std::string_view key,
                int fallback, const std::string& file) {
    const auto found = fields.find(key);
    if (found == fields.end()) {
        return fallback;
    }
    int value = 0;
    const std::string& text = found->second;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (error != std::errc() || end != text.data() + text.size() || value < 1) {
        throw DataFileError(file, "ImageJ description",
                            std::string(key) + "=\"" + text + "\" is not a positive count");
    }
    return value;
}

// Micrometres per ImageJ unit; nullopt for "pixel" and names ImageJ users invent.
std::optional<double> imageJMicrometres(std::string_view unit) {
    // µm as UTF-8, as Latin-1, and as the escape tifffile writes.
    if (unit == "micron" || unit == "microns" || unit == "um" || unit == "\xC2\xB5m" ||
        unit == "\xB5m" || unit == "\\u00B5m") {
        return 1.0;
    }
    if (unit == "nm") {
        return 1e-3;
    }
    if (unit == "mm") {
        return 1e3;
    }
    if (unit == "cm") {
        return 1e4;
    }
    if (unit == "m" || unit == "meter") {
        return 1e6;
    }
    if (unit == "inch") {
        return 25400.0;
    }
    return std::nullopt;
}

void planImageJ(TiffFile& file, std::string_view description, int pageCount, TiffVolumePlan& plan) {
    const auto fields = imageJFields(description);
    const TiffPageLayout& layout = plan.layout;
    const int channelPages = imageJCount(fields, "channels", 1, file.name());
    const int frames = imageJCount(fields, "frames", 1, file.name());
    const int images = imageJCount(fields, "images", pageCount, file.name());
    const std::int64_t perSlice = std::int64_t{channelPages} * frames;
    const int slices = imageJCount(
        fields, "slices", images % perSlice == 0 ? static_cast<int>(images / perSlice) : images,
        file.name());
    const std::int64_t planes = perSlice * slices;
    if (planes != images) {
        throw DataFileError(file.name(), "ImageJ description",
                            "channels x slices x frames = " + std::to_string(planes) +
                                " but images=" + std::to_string(images));
    }
    if (planes > pageCount) {
        // ImageJ writes stacks over 4 GiB as one IFD followed by raw planes.
        throw DataFileError(file.name(), "ImageJ description",
                            "images=" + std::to_string(images) + " but the file has " +
                                std::to_string(pageCount) +
                                " pages (ImageJ's contiguous large-stack layout is not supported)");
    }
    plan.info.format = "imagej-tiff";
    plan.info.dims =
        glm::ivec3(static_cast<int>(layout.width), static_cast<int>(layout.height), slices);
    plan.info.channels = channelPages * layout.samples;
    plan.info.channelNames.assign(static_cast<std::size_t>(plan.info.channels), "");
    // Hyperstack order is XYCZT, channels fastest (ij.ImagePlus.getStackIndex).
    plan.pages.resize(static_cast<std::size_t>(channelPages) * static_cast<std::size_t>(slices));
    for (int c = 0; c < channelPages; ++c) {
        for (int z = 0; z < slices; ++z) {
            plan.pages[static_cast<std::size_t>(c * slices + z)] = z * channelPages + c;
        }
    }
    if (frames > 1) {
        spdlog::warn("{}: {} time points; Marion reads time point 0 only", file.name(), frames);
    }

    const auto unit = fields.find("unit");
    // 0 when uncalibrated (a plain double: GCC 12 misreads an optional here).
    const double micrometres =
        unit == fields.end() ? 0.0 : imageJMicrometres(unit->second).value_or(0.0);
    if (unit != fields.end() && micrometres == 0.0 && unit->second != "pixel") {
        spdlog::warn("{}: ImageJ unit \"{}\" is not a length Marion converts; voxel size unknown",
                     file.name(), unit->second);
    }
    const std::optional<float> xResolution = resolutionTag(file.handle(), TIFFTAG_XRESOLUTION);
    if (micrometres == 0.0 || !xResolution) {
        return;
    }
    const std::optional<float> yResolution = resolutionTag(file.handle(), TIFFTAG_YRESOLUTION);
    double spacing = 1.0; // ImageJ omits spacing= when the z step is 1 unit
    if (const auto found = fields.find("spacing"); found != fields.end()) {
        const std::string& text = found->second;
        const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), spacing);
        if (error != std::errc() || end != text.data() + text.size() || !finitePositive(spacing)) {
            throw DataFileError(file.name(), "ImageJ description",
                                "spacing=\"" + text + "\" is not a positive number");
        }
    }
    const double x = micrometres / static_cast<double>(*xResolution);
    const double y = yResolution ? micrometres / static_cast<double>(*yResolution) : x;
    plan.info.voxelSizeUm = voxelSize(x, y, spacing * micrometres, file.name());
}

void planPlain(TiffFile& file, int pageCount, TiffVolumePlan& plan) {
    const TiffPageLayout& layout = plan.layout;
    plan.info.format = "tiff";
    plan.info.dims =
        glm::ivec3(static_cast<int>(layout.width), static_cast<int>(layout.height), pageCount);
    plan.info.channels = layout.samples;
    plan.info.channelNames.assign(static_cast<std::size_t>(layout.samples), "");
    plan.pages.resize(static_cast<std::size_t>(pageCount));
    for (int page = 0; page < pageCount; ++page) {
        plan.pages[static_cast<std::size_t>(page)] = page;
    }
    std::uint16_t unit = RESUNIT_INCH;
    TIFFGetFieldDefaulted(file.handle(), TIFFTAG_RESOLUTIONUNIT, &unit);
    const double micrometresPerUnit = unit == RESUNIT_INCH         ? 25400.0
                                      : unit == RESUNIT_CENTIMETER ? 10000.0
                                                                   : 0.0;
    const std::optional<float> x = resolutionTag(file.handle(), TIFFTAG_XRESOLUTION);
    if (micrometresPerUnit == 0.0 || !x) {
        return;
    }
    const std::optional<float> y = resolutionTag(file.handle(), TIFFTAG_YRESOLUTION);
    plan.info.voxelSizeUm = voxelSize(
        micrometresPerUnit / static_cast<double>(*x),
        y ? std::optional<double>(micrometresPerUnit / static_cast<double>(*y)) : std::nullopt,
        std::nullopt, file.name());
}

TiffVolumePlan planVolume(TiffFile& file) {
    const int pageCount = file.pageCount();
    file.selectPage(0);
    TiffVolumePlan plan;
    plan.layout = readPageLayout(file, 0);
    plan.info.type = plan.layout.voxelType();
    char* text = nullptr;
    const std::string_view description =
        TIFFGetField(file.handle(), TIFFTAG_IMAGEDESCRIPTION, &text) == 1 && text != nullptr
            ? std::string_view(text)
            : std::string_view();
    if (const std::optional<OmePixels> ome = parseOmeXml(description, file.name())) {
        planOme(file, *ome, pageCount, plan);
    } else if (description.starts_with("ImageJ=")) {
        planImageJ(file, description, pageCount, plan);
    } else {
        planPlain(file, pageCount, plan);
    }
    return plan;
}

std::vector<int> distinctPages(const std::vector<int>& pages) {
    std::vector<int> sorted = pages;
    std::sort(sorted.begin(), sorted.end());
    sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
    return sorted;
}

void checkStacks(TiffFile& file, const TiffPageLayout& first, const TiffPageLayout& layout,
                 int page) {
    if (!layout.stacksWith(first)) {
        file.fail(pageWhere(page),
                  "is " + layout.describe() + " but page 0 is " + first.describe());
    }
}

} // namespace

TiffFile::TiffFile(const std::filesystem::path& path)
    : mName(path.string()) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        throw IoError("cannot open " + mName + ": " + std::strerror(errno));
    }
    struct stat status {};
    if (::fstat(fd, &status) != 0 || !S_ISREG(status.st_mode)) {
        ::close(fd);
        throw IoError("cannot read " + mName + ": not a regular file");
    }
    mByteSize = static_cast<std::uint64_t>(status.st_size);
    TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
    TIFFOpenOptionsSetErrorHandlerExtR(options, &collectError, this);
    TIFFOpenOptionsSetWarningHandlerExtR(options, &logWarning, this);
    TIFFOpenOptionsSetMaxSingleMemAlloc(options, MAX_LIBTIFF_ALLOCATION);
    // Memory-mapped (libtiff's default): with read() instead, each
    // TIFFSetDirectory walks the IFD chain in small reads, and inspecting
    // cell06.ome.tif's 58 mapped pages took 90 ms instead of 1 ms. libtiff
    // bounds every access by the mapped size, so a corrupt offset is an
    // error; only a file truncated by another process during the read could
    // fault.
    mTiff = TIFFFdOpenExt(fd, mName.c_str(), "r", options);
    TIFFOpenOptionsFree(options);
    if (mTiff == nullptr) {
        ::close(fd); // TIFFFdOpenExt leaves it open on failure
        fail("header", "not a readable TIFF file");
    }
}

TiffFile::~TiffFile() {
    if (mTiff != nullptr) {
        TIFFClose(mTiff);
    }
}

void TiffFile::addMessage(const std::string& message) {
    if (mMessages.size() >= MAX_MESSAGE_BYTES) {
        return;
    }
    mMessages += mMessages.empty() ? "" : "; ";
    mMessages += message;
    if (mMessages.size() >= MAX_MESSAGE_BYTES) {
        mMessages += " ...";
    }
}

void TiffFile::fail(const std::string& where, const std::string& why) {
    std::string message = why;
    if (!mMessages.empty()) {
        message += " (libtiff: " + mMessages + ")";
        mMessages.clear();
    }
    throw DataFileError(mName, where, message);
}

int TiffFile::pageCount() {
    mMessages.clear();
    const tdir_t count = TIFFNumberOfDirectories(mTiff);
    if (!mMessages.empty()) {
        fail(pageWhere(static_cast<int>(count)),
             "cannot be reached: the chain of page directories breaks after " +
                 std::to_string(count) + (count == 1 ? " page" : " pages") +
                 " (a truncated file?)");
    }
    if (count == 0 || count > static_cast<tdir_t>(std::numeric_limits<int>::max())) {
        fail("header", "has no readable page");
    }
    return static_cast<int>(count);
}

void TiffFile::selectPage(int page) {
    mMessages.clear();
    if (TIFFSetDirectory(mTiff, static_cast<tdir_t>(page)) != 1 || !mMessages.empty()) {
        fail(pageWhere(page), "its directory (IFD) cannot be read");
    }
}

bool TiffPageLayout::stacksWith(const TiffPageLayout& other) const noexcept {
    return width == other.width && height == other.height && samples == other.samples &&
           kind == other.kind && planarSeparate == other.planarSeparate;
}

std::string TiffPageLayout::describe() const {
    return shape(width, height) + " with " + std::to_string(samples) + " " + kindName(kind) +
           (samples == 1 ? " sample" : " samples") + " per pixel";
}

TiffPageLayout readPageLayout(TiffFile& file, int page) {
    TIFF* tiff = file.handle();
    const std::string where = pageWhere(page);
    TiffPageLayout layout;
    if (TIFFGetField(tiff, TIFFTAG_IMAGEWIDTH, &layout.width) != 1 ||
        TIFFGetField(tiff, TIFFTAG_IMAGELENGTH, &layout.height) != 1) {
        file.fail(where, "has no ImageWidth or ImageLength");
    }
    constexpr auto MAX_SIDE = static_cast<std::uint32_t>(std::numeric_limits<int>::max());
    if (layout.width == 0 || layout.height == 0 || layout.width > MAX_SIDE ||
        layout.height > MAX_SIDE) {
        file.fail(where, "is " + shape(layout.width, layout.height) + " pixels");
    }
    std::uint16_t samples = 1;
    std::uint16_t bits = 1;
    std::uint16_t format = SAMPLEFORMAT_UINT;
    std::uint16_t planar = PLANARCONFIG_CONTIG;
    std::uint16_t compression = COMPRESSION_NONE;
    std::uint16_t photometric = PHOTOMETRIC_MINISBLACK;
    std::uint32_t depth = 1;
    TIFFGetFieldDefaulted(tiff, TIFFTAG_SAMPLESPERPIXEL, &samples);
    TIFFGetFieldDefaulted(tiff, TIFFTAG_BITSPERSAMPLE, &bits);
    TIFFGetFieldDefaulted(tiff, TIFFTAG_SAMPLEFORMAT, &format);
    TIFFGetFieldDefaulted(tiff, TIFFTAG_PLANARCONFIG, &planar);
    TIFFGetFieldDefaulted(tiff, TIFFTAG_COMPRESSION, &compression);
    TIFFGetField(tiff, TIFFTAG_PHOTOMETRIC, &photometric);
    TIFFGetField(tiff, TIFFTAG_IMAGEDEPTH, &depth);
    if (samples == 0) {
        file.fail(where, "has SamplesPerPixel 0");
    }
    if (depth != 1) {
        file.fail(where, "has ImageDepth " + std::to_string(depth) +
                             " (volumetric tiles), which Marion does not read");
    }
    const std::optional<SampleKind> kind = sampleKind(format, bits);
    if (!kind) {
        file.fail(where, "stores " + sampleFormatName(format, bits) +
                             " samples; Marion reads 8/16-bit integer and 32-bit float samples");
    }
    if (TIFFIsCODECConfigured(compression) != 1) {
        file.fail(where, "uses compression " + std::to_string(compression) +
                             ", which this libtiff cannot decode");
    }
    if (photometric == PHOTOMETRIC_YCBCR) {
        if (compression != COMPRESSION_JPEG) {
            file.fail(where, "stores subsampled YCbCr samples, which Marion does not read");
        }
        // libjpeg converts to RGB, so each pixel has its three full samples.
        TIFFSetField(tiff, TIFFTAG_JPEGCOLORMODE, JPEGCOLORMODE_RGB);
    }
    layout.samples = samples;
    layout.kind = *kind;
    layout.planarSeparate = planar == PLANARCONFIG_SEPARATE && samples > 1;
    layout.compression = compression;
    layout.tiled = TIFFIsTiled(tiff) != 0;
    if (layout.tiled) {
        if (TIFFGetField(tiff, TIFFTAG_TILEWIDTH, &layout.tileWidth) != 1 ||
            TIFFGetField(tiff, TIFFTAG_TILELENGTH, &layout.tileHeight) != 1 ||
            layout.tileWidth == 0 || layout.tileHeight == 0) {
            file.fail(where, "is tiled but has no valid TileWidth and TileLength");
        }
        // In double: a product of corrupt header fields must not wrap around.
        const double tileBytes = static_cast<double>(layout.tileWidth) * layout.tileHeight *
                                 (layout.planarSeparate ? 1 : samples) *
                                 bytesPerSample(layout.kind);
        if (tileBytes > MAX_TILE_BYTES) {
            file.fail(where, "has " + shape(layout.tileWidth, layout.tileHeight) +
                                 " tiles, larger than any writer makes");
        }
    } else {
        TIFFGetFieldDefaulted(tiff, TIFFTAG_ROWSPERSTRIP, &layout.rowsPerStrip);
        layout.rowsPerStrip = std::clamp<std::uint32_t>(layout.rowsPerStrip, 1, layout.height);
    }
    return layout;
}

void checkPlausibleSize(const TiffFile& file, const TiffPageLayout& layout, double samples) {
    // The slack covers headers of tiny files, where the ratio means little.
    constexpr double SLACK = 64 << 10;
    const double bytes = samples * bytesPerSample(layout.kind);
    const double limit = static_cast<double>(file.byteSize()) *
                             static_cast<double>(maxExpansion(layout.compression)) +
                         SLACK;
    if (bytes > limit) {
        throw DataFileError(file.name(), "header",
                            "claims " + std::to_string(bytes / 1e6) + " MB of samples, more than " +
                                std::to_string(file.byteSize()) +
                                " bytes of data with compression " +
                                std::to_string(layout.compression) + " can hold");
    }
}

void decodePage(TiffFile& file, const TiffPageLayout& layout, int page,
                std::span<const SliceTarget> targets) {
    if (targets.empty()) {
        return;
    }
    TIFF* tiff = file.handle();
    const std::string where = pageWhere(page);
    const RowWriter write = rowWriter(layout.kind);
    const auto sampleBytes = static_cast<std::size_t>(bytesPerSample(layout.kind));
    // Samples of one pixel lie `stride` samples apart in a decoded row.
    const std::size_t stride = layout.planarSeparate ? 1 : static_cast<std::size_t>(layout.samples);
    const std::size_t width = layout.width;
    const std::size_t height = layout.height;
    for (const SliceTarget& target : targets) {
        MARION_ASSERT(target.volume->dims().x == static_cast<int>(width) &&
                          target.volume->dims().y == static_cast<int>(height) &&
                          target.volume->type() == layout.voxelType() &&
                          target.sample < layout.samples,
                      "decodePage(): target volume does not match the page");
    }
    // With separate planes each sample has its own strips or tiles; with
    // contiguous samples plane 0 holds them all.
    std::vector<int> planes;
    for (const SliceTarget& target : targets) {
        planes.push_back(layout.planarSeparate ? target.sample : 0);
    }
    std::sort(planes.begin(), planes.end());
    planes.erase(std::unique(planes.begin(), planes.end()), planes.end());
    const std::size_t planesNeeded =
        layout.planarSeparate ? static_cast<std::size_t>(planes.back()) + 1 : 1;

    const auto copyRows = [&](const std::uint8_t* data, std::size_t rowBytes, int plane,
                              std::size_t x0, std::size_t y0, std::size_t columns,
                              std::size_t rows) {
        for (const SliceTarget& target : targets) {
            if (layout.planarSeparate && target.sample != plane) {
                continue;
            }
            const std::size_t offset =
                layout.planarSeparate ? 0 : static_cast<std::size_t>(target.sample);
            for (std::size_t r = 0; r < rows; ++r) {
                const std::size_t y = y0 + r;
                const std::size_t bad = write(
                    data + r * rowBytes + offset * sampleBytes, stride, columns, *target.volume,
                    target.volume->index(static_cast<int>(x0), static_cast<int>(y), target.z));
                if (bad != NO_BAD_SAMPLE) {
                    const float value = target.volume->valueAt(static_cast<int>(x0 + bad),
                                                               static_cast<int>(y), target.z);
                    file.fail(where, "sample " + std::to_string(target.sample) + " of pixel (" +
                                         std::to_string(x0 + bad) + ", " + std::to_string(y) +
                                         ") is " + (std::isnan(value) ? "NaN" : "infinite"));
                }
            }
        }
    };

    std::vector<std::uint8_t> buffer;
    if (layout.tiled) {
        const std::size_t rowBytes = std::size_t{layout.tileWidth} * stride * sampleBytes;
        const std::size_t tileBytes = rowBytes * layout.tileHeight;
        const std::size_t across = (width + layout.tileWidth - 1) / layout.tileWidth;
        const std::size_t down = (height + layout.tileHeight - 1) / layout.tileHeight;
        if (TIFFTileSize64(tiff) != tileBytes ||
            TIFFNumberOfTiles(tiff) < across * down * planesNeeded) {
            file.fail(where, "has a tile layout libtiff does not agree with");
        }
        checkPlausibleSize(file, layout, static_cast<double>(tileBytes / sampleBytes));
        buffer.resize(tileBytes);
        for (const int plane : planes) {
            for (std::size_t ty = 0; ty < down; ++ty) {
                for (std::size_t tx = 0; tx < across; ++tx) {
                    const auto tile = static_cast<std::uint32_t>(
                        static_cast<std::size_t>(plane) * across * down + ty * across + tx);
                    const tmsize_t got = TIFFReadEncodedTile(tiff, tile, buffer.data(),
                                                             static_cast<tmsize_t>(tileBytes));
                    if (got != static_cast<tmsize_t>(tileBytes)) {
                        file.fail(where, "tile " + std::to_string(tile) + " cannot be decoded");
                    }
                    const std::size_t x0 = tx * layout.tileWidth;
                    const std::size_t y0 = ty * layout.tileHeight;
                    copyRows(buffer.data(), rowBytes, plane, x0, y0,
                             std::min<std::size_t>(layout.tileWidth, width - x0),
                             std::min<std::size_t>(layout.tileHeight, height - y0));
                }
            }
        }
        return;
    }
    const std::size_t rowBytes = width * stride * sampleBytes;
    const std::size_t rowsPerStrip = layout.rowsPerStrip;
    const std::size_t stripsPerPlane = (height + rowsPerStrip - 1) / rowsPerStrip;
    if (TIFFNumberOfStrips(tiff) < stripsPerPlane * planesNeeded) {
        file.fail(where, "has fewer strips than its RowsPerStrip implies");
    }
    buffer.resize(rowBytes * rowsPerStrip);
    for (const int plane : planes) {
        for (std::size_t s = 0; s < stripsPerPlane; ++s) {
            const std::size_t y0 = s * rowsPerStrip;
            const std::size_t rows = std::min(rowsPerStrip, height - y0);
            const auto strip =
                static_cast<std::uint32_t>(static_cast<std::size_t>(plane) * stripsPerPlane + s);
            const auto wanted = static_cast<tmsize_t>(rows * rowBytes);
            const tmsize_t got = TIFFReadEncodedStrip(tiff, strip, buffer.data(), wanted);
            if (got != wanted) {
                file.fail(where, "strip " + std::to_string(strip) + " cannot be decoded" +
                                     (got >= 0 ? " (" + std::to_string(got) + " of " +
                                                     std::to_string(wanted) + " bytes)"
                                               : std::string()));
            }
            copyRows(buffer.data(), rowBytes, plane, 0, y0, width, rows);
        }
    }
}

namespace {

// A channel beyond Volume::MAX_VOXELS cannot be read: said when the file is
// inspected, not only when it is read.
void checkVoxelLimit(const TiffFile& file, const VolumeFileInfo& info) {
    const double voxels = static_cast<double>(info.dims.x) * info.dims.y * info.dims.z;
    if (voxels > static_cast<double>(Volume::MAX_VOXELS)) {
        throw DataFileError(file.name(), "header",
                            "a channel of " +
                                shape(static_cast<std::uint64_t>(info.dims.x),
                                      static_cast<std::uint64_t>(info.dims.y)) +
                                "x" + std::to_string(info.dims.z) +
                                " voxels exceeds Marion's volume limit");
    }
}

} // namespace

VolumeFileInfo inspectTiff(const std::filesystem::path& path) {
    TiffFile file(path);
    TiffVolumePlan plan = planVolume(file);
    checkVoxelLimit(file, plan.info);
    for (const int page : distinctPages(plan.pages)) {
        file.selectPage(page);
        checkStacks(file, plan.layout, readPageLayout(file, page), page);
    }
    return plan.info;
}

std::vector<Volume> readTiffChannels(const std::filesystem::path& path,
                                     std::span<const int> channels) {
    TiffFile file(path);
    const TiffVolumePlan plan = planVolume(file);
    const VolumeFileInfo& info = plan.info;
    for (const int channel : channels) {
        if (channel < 0 || channel >= info.channels) {
            throw DataFileError(file.name(), "channel " + std::to_string(channel),
                                "out of range: the file has " + std::to_string(info.channels) +
                                    (info.channels == 1 ? " channel" : " channels"));
        }
    }
    checkVoxelLimit(file, info);
    // Every mapped page must be in the file, whichever channels are read.
    checkPlausibleSize(file, plan.layout,
                       static_cast<double>(plan.layout.width) * plan.layout.height *
                           plan.layout.samples *
                           static_cast<double>(distinctPages(plan.pages).size()));

    std::vector<Volume> volumes;
    volumes.reserve(channels.size());
    for (const int channel : channels) {
        Volume& volume =
            volumes.emplace_back(info.dims, info.type, info.voxelSizeUm.value_or(glm::vec3(1.0f)));
        volume.setName(info.channelNames[static_cast<std::size_t>(channel)]);
    }
    // Pages in file order, each decoded once for every volume that needs it.
    std::map<int, std::vector<SliceTarget>> targets;
    const auto samples = static_cast<std::size_t>(plan.layout.samples);
    for (std::size_t i = 0; i < channels.size(); ++i) {
        const auto channel = static_cast<std::size_t>(channels[i]);
        for (int z = 0; z < info.dims.z; ++z) {
            const int page =
                plan.pages[(channel / samples) * static_cast<std::size_t>(info.dims.z) +
                           static_cast<std::size_t>(z)];
            targets[page].push_back(
                SliceTarget{static_cast<int>(channel % samples), z, &volumes[i]});
        }
    }
    for (const auto& [page, pageTargets] : targets) {
        file.selectPage(page);
        const TiffPageLayout layout = readPageLayout(file, page);
        checkStacks(file, plan.layout, layout, page);
        decodePage(file, layout, page, pageTargets);
    }
    return volumes;
}

} // namespace marion::detail
