#pragma once
// OME-Zarr images (ZarrReader.cpp): OME-NGFF 0.4 on Zarr v2 and 0.5 on Zarr v3
// (with the sharding_indexed codec), read through the byte codecs of
// ZarrCodecs.h into Marion's volumes, chunks decoded in parallel.

#include <marion/data/Volume.h>
#include <marion/data/VolumeFile.h>

#include <filesystem>
#include <span>
#include <vector>

namespace marion::detail {

// Whether the folder `path` is a Zarr group or array: it holds .zgroup,
// .zattrs or .zarray (Zarr v2) or zarr.json (Zarr v3).
[[nodiscard]] bool isZarrFolder(const std::filesystem::path& path);

// The OME-Zarr image at `path` (format "ome-zarr") at the level `options`
// asks for; reads the group's and that level's metadata only.
[[nodiscard]] VolumeFileInfo inspectZarr(const std::filesystem::path& path,
                                         const VolumeReadOptions& options);
// The channels of the OME-Zarr image at `path`, decoding each chunk once.
[[nodiscard]] std::vector<Volume> readZarrChannels(const std::filesystem::path& path,
                                                   std::span<const int> channels,
                                                   const VolumeReadOptions& options);

} // namespace marion::detail
