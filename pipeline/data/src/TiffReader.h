#pragma once
// libtiff behind Marion's errors: one open file whose libtiff messages go to
// this handle (TIFFOpenOptions, libtiff 4.5) instead of a process-wide
// handler, so concurrent reads neither print to stderr nor mix their messages,
// and page decoding straight into the z-slices of paged volumes.

#include "VoxelRows.h"

#include <marion/data/Volume.h>
#include <marion/data/VolumeFile.h>

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

using TIFF = struct tiff;

namespace marion::detail {

class TiffFile {
public:
    // Opens `path` read-only; throws IoError when the OS cannot open it,
    // DataFileError when it is not a TIFF.
    explicit TiffFile(const std::filesystem::path& path);
    ~TiffFile();
    TiffFile(const TiffFile&) = delete;
    TiffFile& operator=(const TiffFile&) = delete;
    TiffFile(TiffFile&&) = delete;
    TiffFile& operator=(TiffFile&&) = delete;

    [[nodiscard]] TIFF* handle() const noexcept { return mTiff; }
    // The path as errors print it.
    [[nodiscard]] const std::string& name() const noexcept { return mName; }
    [[nodiscard]] std::uint64_t byteSize() const noexcept { return mByteSize; }

    // Number of pages (IFDs) in the main chain; throws DataFileError when the
    // chain breaks (a truncated file) or loops.
    [[nodiscard]] int pageCount();
    // Makes `page` current; throws DataFileError naming it when its IFD cannot be read.
    void selectPage(int page);
    // Throws DataFileError(name, where, why + what libtiff reported since the
    // last call).
    [[noreturn]] void fail(const std::string& where, const std::string& why);

    // Appends libtiff's message; called by the per-handle error handler.
    void addMessage(const std::string& message);

private:
    TIFF* mTiff = nullptr;
    std::string mName;
    std::string mMessages;
    std::uint64_t mByteSize = 0;
};

struct TiffPageLayout {
    std::uint32_t width = 0;
    std::uint32_t height = 0;
    int samples = 1;
    SampleKind kind = SampleKind::UInt8;
    bool planarSeparate = false;
    bool tiled = false;
    std::uint32_t tileWidth = 0;
    std::uint32_t tileHeight = 0;
    std::uint32_t rowsPerStrip = 0;
    int compression = 1;

    [[nodiscard]] VoxelType voxelType() const noexcept { return voxelTypeOf(kind); }
    // Same size and sample layout, so the pages stack into one volume.
    [[nodiscard]] bool stacksWith(const TiffPageLayout& other) const noexcept;
    // "1024x1024, 1 sample of uint8 per pixel", for messages.
    [[nodiscard]] std::string describe() const;
};

// The current page's layout; throws DataFileError naming `page` for a
// sample format, bit depth or layout Marion does not read.
[[nodiscard]] TiffPageLayout readPageLayout(TiffFile& file, int page);

// Copy sample `sample` of the page into z-slice `z` of `volume`.
struct SliceTarget {
    int sample = 0;
    int z = 0;
    Volume* volume = nullptr;
};

// Decodes the current page (with `layout`) strip by strip or tile by tile into
// the targets, whose volumes must have the page's width, height and voxel
// type. Throws DataFileError naming `page` for undecodable or truncated data
// and for NaN or infinite float samples.
void decodePage(TiffFile& file, const TiffPageLayout& layout, int page,
                std::span<const SliceTarget> targets);

// Throws DataFileError(file, "header", why) when `samples` samples of pages
// like `layout` would decode to more bytes than the file's size allows at
// the largest ratio its compression reaches: a corrupt header must not make
// a loader allocate memory the file could never fill.
// (`samples` is a double, so products of header fields cannot wrap around.)
void checkPlausibleSize(const TiffFile& file, const TiffPageLayout& layout, double samples);

// The TIFF volume in `path` (format "ome-tiff", "imagej-tiff" or "tiff").
[[nodiscard]] VolumeFileInfo inspectTiff(const std::filesystem::path& path);
[[nodiscard]] std::vector<Volume> readTiffChannels(const std::filesystem::path& path,
                                                   std::span<const int> channels);

} // namespace marion::detail
