// Fuzzes the TIFF volume reader (pipeline/data/include/marion/data/VolumeFile.h)
// with the input as a .tif file: inspectVolume, then readVolumeChannel for
// some of the channels it reports and readVolumeChannels for them together,
// which must agree. Plain TIFF, OME-TIFF and ImageJ TIFF all come through
// here (the OME-XML and ImageJ descriptions are part of the file).
#include "FuzzSupport.h"

#include <marion/data/VolumeFile.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

namespace {

using marion::fuzz::check;

bool positiveFinite(const glm::vec3& v) {
    return marion::fuzz::finite(v) && v.x > 0.0f && v.y > 0.0f && v.z > 0.0f;
}

void checkInfo(const marion::VolumeFileInfo& info) {
    check(info.dims.x > 0 && info.dims.y > 0 && info.dims.z > 0, "volume dims are positive");
    check(static_cast<std::int64_t>(info.dims.x) * info.dims.y * info.dims.z <=
              marion::Volume::MAX_VOXELS,
          "volume voxel count <= Volume::MAX_VOXELS");
    check(info.channels >= 1, "a volume has at least one channel");
    check(info.channelNames.size() == static_cast<std::size_t>(info.channels),
          "one channel name per channel");
    check(info.format == "tiff" || info.format == "ome-tiff" || info.format == "imagej-tiff",
          "a TIFF file's format is tiff, ome-tiff or imagej-tiff");
    check(!info.voxelSizeUm || positiveFinite(*info.voxelSizeUm),
          "a voxel size from the file is finite and positive");
}

void checkVolume(const marion::Volume& volume, const marion::VolumeFileInfo& info, int channel) {
    check(volume.dims() == info.dims, "a channel has the dims inspectVolume reported");
    check(volume.type() == info.type, "a channel has the type inspectVolume reported");
    const auto expected = static_cast<std::size_t>(info.dims.x) *
                          static_cast<std::size_t>(info.dims.y) *
                          static_cast<std::size_t>(info.dims.z);
    check(volume.voxelCount() == expected, "voxel count is dims.x * dims.y * dims.z");
    check(positiveFinite(volume.voxelSizeUm()), "voxel size is finite and positive");
    check(!info.voxelSizeUm || volume.voxelSizeUm() == *info.voxelSizeUm,
          "a channel has the voxel size inspectVolume reported");
    check(volume.name() == info.channelNames[static_cast<std::size_t>(channel)],
          "a channel is named as inspectVolume reported");
    volume.visit([&](const auto& voxels) {
        check(voxels.size() == expected, "the voxel array holds voxelCount() voxels");
        using T = typename std::decay_t<decltype(voxels)>::value_type;
        if constexpr (std::is_same_v<T, float>) {
            for (std::size_t i = 0; i < voxels.size(); ++i) {
                check(std::isfinite(voxels[i]), "float voxels are finite");
            }
        }
    });
}

bool sameVoxels(const marion::Volume& a, const marion::Volume& b) {
    if (a.type() != b.type() || a.voxelCount() != b.voxelCount()) {
        return false;
    }
    return a.visit([&](const auto& left) {
        using Array = std::decay_t<decltype(left)>;
        const Array& right = b.voxels<typename Array::value_type>();
        for (std::size_t i = 0; i < left.size(); ++i) {
            if (std::memcmp(&left[i], &right[i], sizeof(left[i])) != 0) {
                return false;
            }
        }
        return true;
    });
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static marion::fuzz::InputFile file(".tif");
    const auto& path = file.write(data, size);
    marion::fuzz::expectLoaderErrors("inspectVolume/readVolumeChannel", [&] {
        const marion::VolumeFileInfo info = marion::inspectVolume(path);
        checkInfo(info);
        // The first channels and the last: a corrupt SizeC can claim many.
        std::vector<int> channels;
        for (int c = 0; c < std::min(info.channels, 3); ++c) {
            channels.push_back(c);
        }
        if (info.channels > 3) {
            channels.push_back(info.channels - 1);
        }
        std::vector<marion::Volume> single;
        for (const int c : channels) {
            single.push_back(marion::readVolumeChannel(path, c));
            checkVolume(single.back(), info, c);
        }
        const std::vector<marion::Volume> together = marion::readVolumeChannels(path, channels);
        check(together.size() == channels.size(), "readVolumeChannels gives one volume each");
        for (std::size_t i = 0; i < channels.size(); ++i) {
            check(sameVoxels(single[i], together[i]),
                  "readVolumeChannels reads what readVolumeChannel reads");
        }
        // A channel past the last is refused with the documented error.
        bool refused = false;
        try {
            static_cast<void>(marion::readVolumeChannel(path, info.channels));
        } catch (const marion::DataFileError&) {
            refused = true;
        }
        check(refused, "readVolumeChannel throws DataFileError for a channel out of range");
    });
    return 0;
}
