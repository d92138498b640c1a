#include "SliceFolder.h"
#include "TiffReader.h"
#include "ZarrReader.h"

#include <marion/core/Error.h>
#include <marion/data/VolumeFile.h>

namespace marion {
namespace {

enum class VolumeSource : std::uint8_t { Tiff, Zarr, SliceFolder };

// What kind of volume `path` holds; throws IoError when it does not exist.
// A Zarr folder is recognised by its metadata before it could be taken for
// a slice folder.
VolumeSource sourceOf(const std::filesystem::path& path) {
    std::error_code error;
    const std::filesystem::file_status status = std::filesystem::status(path, error);
    if (error || !std::filesystem::exists(status)) {
        throw IoError("cannot open " + path.string() + ": " +
                      (error ? error.message() : "no such file or directory"));
    }
    if (!std::filesystem::is_directory(status)) {
        return VolumeSource::Tiff;
    }
    return detail::isZarrFolder(path) ? VolumeSource::Zarr : VolumeSource::SliceFolder;
}

// TIFF files and slice folders have one resolution level.
void requireSingleLevel(const std::filesystem::path& path, const VolumeReadOptions& options) {
    if (options.level && *options.level != 0) {
        throw DataFileError(path.string(), "level " + std::to_string(*options.level),
                            "out of range: the file has 1 level (only OME-Zarr has pyramids)");
    }
}

} // namespace

VolumeFileInfo inspectVolume(const std::filesystem::path& path, const VolumeReadOptions& options) {
    switch (sourceOf(path)) {
    case VolumeSource::Zarr:
        return detail::inspectZarr(path, options);
    case VolumeSource::SliceFolder:
        requireSingleLevel(path, options);
        return detail::inspectSliceFolder(path);
    case VolumeSource::Tiff:
        break;
    }
    requireSingleLevel(path, options);
    return detail::inspectTiff(path);
}

Volume readVolumeChannel(const std::filesystem::path& path, int channel,
                         const VolumeReadOptions& options) {
    std::vector<Volume> volumes =
        readVolumeChannels(path, std::span<const int>(&channel, 1), options);
    return std::move(volumes.front());
}

std::vector<Volume> readVolumeChannels(const std::filesystem::path& path,
                                       std::span<const int> channels,
                                       const VolumeReadOptions& options) {
    switch (sourceOf(path)) {
    case VolumeSource::Zarr:
        return detail::readZarrChannels(path, channels, options);
    case VolumeSource::SliceFolder:
        requireSingleLevel(path, options);
        return detail::readSliceFolderChannels(path, channels);
    case VolumeSource::Tiff:
        break;
    }
    requireSingleLevel(path, options);
    return detail::readTiffChannels(path, channels);
}

} // namespace marion
