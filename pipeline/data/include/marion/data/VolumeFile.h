#pragma once
// Volume files: microscopy z-stacks as TIFF, OME-TIFF or ImageJ TIFF (through
// libtiff), as OME-Zarr (OME-NGFF 0.4 on Zarr v2, 0.5 on Zarr v3 with
// sharding; a folder named like a file, "cell.ome.zarr"), or as a folder of
// slice images, one PNG or TIFF per z, sorted by name with digit runs compared
// as numbers (Fiji's image sequence order).
//
// Channels: OME-XML Pixels/SizeC (any DimensionOrder; only time point T = 0 is
// read, and a warning is logged when SizeT > 1), OME-Zarr's "c" axis, ImageJ
// channels=, or the samples of a pixel (SamplesPerPixel > 1, RGB PNG slices).
// Voxel types: 8/16-bit unsigned and 32-bit float as stored; signed 8/16-bit
// integers are converted exactly to Float32 (and OME-Zarr float64 to Float32,
// finite values only). Any malformed or unsupported file throws
// DataFileError naming the file (or the slice file) and the page, byte or
// metadata element where it broke; a file that cannot be opened throws IoError.

#include <marion/core/Export.h>
#include <marion/data/Volume.h>

#include <glm/vec3.hpp>

#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace marion {

struct VolumeFileInfo {
    glm::ivec3 dims{0}; // x, y, z of one channel
    int channels = 1;   // channels readVolumeChannel accepts: 0 .. channels - 1
    VoxelType type = VoxelType::UInt8;
    // From OME PhysicalSizeX/Y/Z (converted to µm), ImageJ's unit, spacing and
    // XResolution, or TIFF XResolution/YResolution in inch or cm. When the file
    // gives the pixel size but no z step, z is taken equal to x (logged).
    // nullopt when the file does not say.
    std::optional<glm::vec3> voxelSizeUm;
    std::vector<std::string> channelNames; // one per channel, empty where unnamed
    // "ome-tiff", "tiff", "imagej-tiff", "ome-zarr" or "slices"
    std::string format;
    int levels = 1; // resolution levels in the file (an OME-Zarr pyramid), 0 the finest
    int level = 0;  // the level described here
    // Where voxel (0, 0, 0)'s centre lies: OME-Zarr's translation; 0 elsewhere.
    glm::vec3 originUm{0.0f};
};

struct VolumeReadOptions {
    // Resolution level of a multiscale pyramid (OME-Zarr): 0 is the finest.
    // nullopt picks the finest level whose one channel fits Volume::MAX_VOXELS.
    std::optional<int> level;
};

// Geometry, type and metadata of the volume at `path` (a TIFF file, an
// OME-Zarr folder or a slice folder) at `options.level`; reads headers of
// every page or slice it maps, or the Zarr metadata, but no pixels. Throws
// DataFileError for a malformed or unsupported file or a level the file does
// not have, IoError when it cannot be opened.
[[nodiscard]] MARION_EXPORT VolumeFileInfo inspectVolume(const std::filesystem::path& path,
                                                         const VolumeReadOptions& options = {});

// Channel `channel` as a volume with the file's dims, type and voxel size
// (1 µm per axis when unknown), origin (VolumeFileInfo::originUm) and the
// channel's name. Throws DataFileError for a channel or level out of range, a
// malformed, truncated or unsupported file, or NaN/Inf in float data; IoError
// when it cannot be opened.
[[nodiscard]] MARION_EXPORT Volume readVolumeChannel(const std::filesystem::path& path,
                                                     int channel = 0,
                                                     const VolumeReadOptions& options = {});

// The volumes of `channels`, in that order, decoding each page, slice or
// chunk once. Throws as readVolumeChannel.
[[nodiscard]] MARION_EXPORT std::vector<Volume>
readVolumeChannels(const std::filesystem::path& path, std::span<const int> channels,
                   const VolumeReadOptions& options = {});

} // namespace marion
