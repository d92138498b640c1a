#include "SliceFolder.h"
#include "TiffReader.h"

#include <marion/core/Error.h>
#include <marion/data/VolumeFile.h>

namespace marion {
namespace {

// Whether `path` is a slice folder; throws IoError when it does not exist.
bool isSliceFolder(const std::filesystem::path& path) {
    std::error_code error;
    const std::filesystem::file_status status = std::filesystem::status(path, error);
    if (error || !std::filesystem::exists(status)) {
        throw IoError("cannot open " + path.string() + ": " +
                      (error ? error.message() : "no such file or directory"));
    }
    return std::filesystem::is_directory(status);
}

} // namespace

VolumeFileInfo inspectVolume(const std::filesystem::path& path) {
    return isSliceFolder(path) ? detail::inspectSliceFolder(path) : detail::inspectTiff(path);
}

Volume readVolumeChannel(const std::filesystem::path& path, int channel) {
    std::vector<Volume> volumes = readVolumeChannels(path, std::span<const int>(&channel, 1));
    return std::move(volumes.front());
}

std::vector<Volume> readVolumeChannels(const std::filesystem::path& path,
                                       std::span<const int> channels) {
    return isSliceFolder(path) ? detail::readSliceFolderChannels(path, channels)
                               : detail::readTiffChannels(path, channels);
}

} // namespace marion
