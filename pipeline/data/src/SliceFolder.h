#pragma once
// Folders of slice images, one PNG or single-page TIFF per z (SliceFolder.cpp).

#include <marion/data/Volume.h>
#include <marion/data/VolumeFile.h>

#include <filesystem>
#include <span>
#include <vector>

namespace marion::detail {

// The slice folder at `path` (format "slices"); reads every slice's header.
[[nodiscard]] VolumeFileInfo inspectSliceFolder(const std::filesystem::path& path);
// The channels of the slice folder at `path`, decoding each slice once.
[[nodiscard]] std::vector<Volume> readSliceFolderChannels(const std::filesystem::path& path,
                                                          std::span<const int> channels);

} // namespace marion::detail
