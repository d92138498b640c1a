// Fuzzes the OME-Zarr reader (pipeline/data/src/ZarrReader.cpp through
// VolumeFile.h). Zarr is a folder, so the input is one file of a small image
// whose other files are fixed and valid: the first byte picks which image and
// which of its files the rest of the input replaces (a chunk through each
// compressor, a Zarr v3 shard with and without a checksummed index, the
// .zarray or the .zattrs), then inspectVolume and readVolumeChannels run on
// the image. Every image is 10 x 9 x 3 voxels of 2 channels (c, z, y, x), one
// chunk or shard per channel; channel 1's is missing and reads as the fill
// value.
#include "FuzzSupport.h"

#include <marion/data/VolumeFile.h>

#include <array>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

namespace {

namespace fs = std::filesystem;
using marion::fuzz::check;

constexpr const char* ZATTRS = R"({"multiscales": [{"version": "0.4", "axes": [
  {"name": "c", "type": "channel"}, {"name": "z", "type": "space", "unit": "micrometer"},
  {"name": "y", "type": "space", "unit": "micrometer"},
  {"name": "x", "type": "space", "unit": "nanometer"}],
 "datasets": [{"path": "0", "coordinateTransformations": [
  {"type": "scale", "scale": [1, 0.29, 0.05, 50]}, {"type": "translation",
  "translation": [0, 1, 2, 3]}]}]}], "omero": {"channels": [{"label": "a"}, {"label": "b"}]}})";

std::string zarray(const std::string& dtype, const std::string& compressor) {
    return R"({"zarr_format": 2, "shape": [2, 3, 9, 10], "chunks": [1, 3, 9, 10], "dtype": ")" +
           dtype + R"(", "compressor": )" + compressor +
           R"(, "fill_value": 5, "order": "C", "filters": null, "dimension_separator": "."})";
}

std::string groupJson() {
    return R"({"zarr_format": 3, "node_type": "group", "attributes": {"ome": {"version": "0.5",
"multiscales": [{"axes": [{"name": "c", "type": "channel"}, {"name": "z", "type": "space"},
 {"name": "y", "type": "space"}, {"name": "x", "type": "space"}],
 "datasets": [{"path": "0", "coordinateTransformations": [
  {"type": "scale", "scale": [1, 0.29, 0.05, 0.05]}]}]}]}}})";
}

// A v3 array of shards of one channel, inner chunks of 1 x 2 x 4 x 4.
std::string shardedJson(const std::string& dataType, const std::string& innerCodecs,
                        const std::string& indexCodecs, const char* location) {
    return R"({"zarr_format": 3, "node_type": "array", "shape": [2, 3, 9, 10],
"data_type": ")" +
           dataType +
           R"(", "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": [1, 4, 12, 12]}},
"chunk_key_encoding": {"name": "default"}, "fill_value": 3,
"codecs": [{"name": "sharding_indexed", "configuration": {"chunk_shape": [1, 2, 4, 4],
 "codecs": )" +
           innerCodecs + R"(, "index_codecs": )" + indexCodecs + R"(, "index_location": ")" +
           location + R"("}}]})";
}

struct Image {
    fs::path root;
    fs::path fuzzed; // relative to root: the file the input replaces
};

void writeFile(const fs::path& path, const std::string& text) {
    fs::create_directories(path.parent_path());
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << text;
    if (!out) {
        marion::fuzz::fail("cannot write " + path.string());
    }
}

// The images, written once per process under /dev/shm (or the temp folder).
class Images {
public:
    Images() {
        std::error_code error;
        fs::path folder = "/dev/shm";
        if (!fs::is_directory(folder, error)) {
            folder = fs::temp_directory_path();
        }
        mFolder = folder / ("marion-fuzz-zarr-" + std::to_string(::getpid()));
        const std::array<std::pair<const char*, std::string>, 5> v2{{
            {"|u1", "null"},
            {"<u2", R"({"id": "blosc", "cname": "lz4", "clevel": 5, "shuffle": 1})"},
            {">i2", R"({"id": "zstd", "level": 3})"},
            {"<f4", R"({"id": "zlib", "level": 5})"},
            {">f8", R"({"id": "gzip", "level": 5})"},
        }};
        for (const auto& [dtype, compressor] : v2) {
            const fs::path root = mFolder / ("v2-" + std::to_string(mImages.size()) + ".ome.zarr");
            writeFile(root / ".zgroup", R"({"zarr_format": 2})");
            writeFile(root / ".zattrs", ZATTRS);
            writeFile(root / "0" / ".zarray", zarray(dtype, compressor));
            mImages.push_back({root, "0/0.0.0.0"});
        }
        const std::string bytes = R"({"name": "bytes", "configuration": {"endian": "little"}})";
        const std::string bigBytes = R"({"name": "bytes", "configuration": {"endian": "big"}})";
        const struct {
            const char* dataType;
            std::string codecs;
            std::string index;
            const char* location;
        } v3[] = {
            {"uint8", "[" + bytes + R"(, {"name": "zstd", "configuration": {"level": 1}}])",
             "[" + bytes + R"(, {"name": "crc32c"}])", "end"},
            {"uint16", "[" + bigBytes + "]", "[" + bytes + "]", "start"},
            {"float32",
             "[" + bytes +
                 R"(, {"name": "blosc", "configuration": {"cname": "zstd", "clevel": 1,
                  "shuffle": "bitshuffle", "typesize": 4, "blocksize": 0}}])",
             "[" + bigBytes + "]", "end"},
        };
        for (const auto& image : v3) {
            const fs::path root = mFolder / ("v3-" + std::to_string(mImages.size()) + ".ome.zarr");
            writeFile(root / "zarr.json", groupJson());
            writeFile(root / "0" / "zarr.json",
                      shardedJson(image.dataType, image.codecs, image.index, image.location));
            mImages.push_back({root, "0/c/0/0/0/0"});
        }
        // The metadata itself: the input as .zarray (no chunks), as .zattrs
        // (chunks of none), and as a v3 array's zarr.json.
        fs::path root = mFolder / "zarray.ome.zarr";
        writeFile(root / ".zattrs", ZATTRS);
        mImages.push_back({root, "0/.zarray"});
        root = mFolder / "zattrs.ome.zarr";
        writeFile(root / "0" / ".zarray", zarray("|u1", "null"));
        writeFile(root / "0" / "0.0.0.0", std::string(270, '\x11'));
        mImages.push_back({root, ".zattrs"});
        root = mFolder / "zarrjson.ome.zarr";
        writeFile(root / "zarr.json", groupJson());
        mImages.push_back({root, "0/zarr.json"});
    }
    Images(const Images&) = delete;
    Images& operator=(const Images&) = delete;
    ~Images() {
        std::error_code error;
        fs::remove_all(mFolder, error);
    }

    // The image input byte `selector` picks, with its fuzzed file replaced
    // by `data`.
    const Image& write(std::uint8_t selector, const std::uint8_t* data, std::size_t size) {
        const Image& image = mImages[selector % mImages.size()];
        writeFile(image.root / image.fuzzed,
                  std::string(reinterpret_cast<const char*>(data), size));
        return image;
    }

private:
    fs::path mFolder;
    std::vector<Image> mImages;
};

bool positiveFinite(const glm::vec3& v) {
    return marion::fuzz::finite(v) && v.x > 0.0f && v.y > 0.0f && v.z > 0.0f;
}

void checkVolume(const marion::Volume& volume, const marion::VolumeFileInfo& info, int channel) {
    check(volume.dims() == info.dims, "a channel has the dims inspectVolume reported");
    check(volume.type() == info.type, "a channel has the type inspectVolume reported");
    check(volume.voxelSizeUm() == *info.voxelSizeUm, "a channel has the reported voxel size");
    check(volume.originUm() == info.originUm, "a channel has the reported origin");
    check(volume.name() == info.channelNames[static_cast<std::size_t>(channel)],
          "a channel is named as inspectVolume reported");
    volume.visit([&](const auto& voxels) {
        check(voxels.size() == volume.voxelCount(), "the voxel array holds voxelCount() voxels");
        using T = typename std::decay_t<decltype(voxels)>::value_type;
        if constexpr (std::is_same_v<T, float>) {
            for (std::size_t i = 0; i < voxels.size(); ++i) {
                check(std::isfinite(voxels[i]), "float voxels are finite");
            }
        }
    });
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static Images images;
    if (size == 0) {
        return 0;
    }
    const Image& image = images.write(data[0], data + 1, size - 1);
    marion::fuzz::expectLoaderErrors("inspectVolume/readVolumeChannels", [&] {
        const marion::VolumeFileInfo info = marion::inspectVolume(image.root);
        check(info.format == "ome-zarr", "an OME-Zarr image's format is ome-zarr");
        check(info.dims.x > 0 && info.dims.y > 0 && info.dims.z > 0, "volume dims are positive");
        check(static_cast<std::int64_t>(info.dims.x) * info.dims.y * info.dims.z <=
                  marion::Volume::MAX_VOXELS,
              "volume voxel count <= Volume::MAX_VOXELS");
        check(info.channels >= 1, "a volume has at least one channel");
        check(info.channelNames.size() == static_cast<std::size_t>(info.channels),
              "one channel name per channel");
        check(info.voxelSizeUm && positiveFinite(*info.voxelSizeUm),
              "an OME-Zarr voxel size is finite and positive");
        check(info.levels >= 1 && info.level >= 0 && info.level < info.levels,
              "the level described is one of the image's");
        // A fuzzed .zarray may describe a huge (but legal) image of missing
        // chunks; reading one is slow, not wrong.
        if (static_cast<double>(info.dims.x) * info.dims.y * info.dims.z * info.channels > 1e6) {
            return;
        }
        std::vector<int> channels{0};
        if (info.channels > 1) {
            channels.push_back(info.channels - 1);
        }
        const std::vector<marion::Volume> volumes =
            marion::readVolumeChannels(image.root, channels);
        check(volumes.size() == channels.size(), "readVolumeChannels gives one volume each");
        for (std::size_t i = 0; i < channels.size(); ++i) {
            checkVolume(volumes[i], info, channels[i]);
        }
    });
    return 0;
}
