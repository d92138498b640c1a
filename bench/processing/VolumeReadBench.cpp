// VolumeReadBench: how fast volumes load from the real cell data.
//   BM_ReadOmeTiffChannel    one channel of cell06.ome.tif (deflate, XYCZT):
//                            58 of its 290 pages
//   BM_ReadOmeTiffChannels   all five channels in one pass over the file
//   BM_InspectOmeTiff        metadata only: OME-XML and the 58 mapped IFDs
//   BM_ReadSliceFolder       the same cell's membrane mask as 58 palette PNGs
//   BM_ReadLzwLabels         a 1024x1024x76 uint16 LZW label volume
//   BM_ZeroedVolume          the baseline inside every read: constructing the
//                            zero-filled 1024x1024x58 uint8 volume it fills
// Run: build/release/bench/marion-processing-bench --benchmark_filter=Volume
//      --benchmark_counters_tabular=true
// Each skips with an error when ../shared/data lacks its file.

#include <marion/data/VolumeFile.h>

#include <benchmark/benchmark.h>

#include <array>
#include <filesystem>
#include <numeric>
#include <string>

namespace {

std::filesystem::path sharedData(const std::string& relative) {
    return std::filesystem::path(MARION_SHARED_DATA_DIR) / relative;
}

// Skips `state` unless `path` exists; returns whether it does.
bool require(benchmark::State& state, const std::filesystem::path& path) {
    std::error_code error;
    if (!std::filesystem::exists(path, error)) {
        state.SkipWithError(("shared data " + path.string() + " is absent").c_str());
        return false;
    }
    return true;
}

void countVoxels(benchmark::State& state, const glm::ivec3& dims, int channels) {
    const double voxels = static_cast<double>(dims.x) * dims.y * dims.z * channels;
    state.counters["MVoxel/s"] = benchmark::Counter(
        voxels * static_cast<double>(state.iterations()) / 1e6, benchmark::Counter::kIsRate);
}

void BM_ReadOmeTiffChannel(benchmark::State& state) {
    const auto path = sharedData("allen-hipsc-cell06/cell06.ome.tif");
    if (!require(state, path)) {
        return;
    }
    glm::ivec3 dims(0);
    for (auto _ : state) {
        const marion::Volume volume = marion::readVolumeChannel(path, 2);
        dims = volume.dims();
        benchmark::DoNotOptimize(volume.voxels<std::uint8_t>()[0]);
    }
    countVoxels(state, dims, 1);
}
BENCHMARK(BM_ReadOmeTiffChannel)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ReadOmeTiffChannels(benchmark::State& state) {
    const auto path = sharedData("allen-hipsc-cell06/cell06.ome.tif");
    if (!require(state, path)) {
        return;
    }
    std::array<int, 5> channels{};
    std::iota(channels.begin(), channels.end(), 0);
    glm::ivec3 dims(0);
    for (auto _ : state) {
        const std::vector<marion::Volume> volumes = marion::readVolumeChannels(path, channels);
        dims = volumes.front().dims();
        benchmark::DoNotOptimize(volumes.back().voxels<std::uint8_t>()[0]);
    }
    countVoxels(state, dims, static_cast<int>(channels.size()));
}
BENCHMARK(BM_ReadOmeTiffChannels)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_InspectOmeTiff(benchmark::State& state) {
    const auto path = sharedData("allen-hipsc-cell06/cell06.ome.tif");
    if (!require(state, path)) {
        return;
    }
    for (auto _ : state) {
        benchmark::DoNotOptimize(marion::inspectVolume(path).channels);
    }
}
BENCHMARK(BM_InspectOmeTiff)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ReadSliceFolder(benchmark::State& state) {
    const auto path = sharedData("allen-hipsc-cell06/cell_seg");
    if (!require(state, path)) {
        return;
    }
    glm::ivec3 dims(0);
    for (auto _ : state) {
        const marion::Volume volume = marion::readVolumeChannel(path);
        dims = volume.dims();
        benchmark::DoNotOptimize(volume.voxels<std::uint8_t>()[0]);
    }
    countVoxels(state, dims, 1);
}
BENCHMARK(BM_ReadSliceFolder)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ReadLzwLabels(benchmark::State& state) {
    const auto path = sharedData("allen-aicsimage-labels/input_1_cellWholeIndex.tiff");
    if (!require(state, path)) {
        return;
    }
    glm::ivec3 dims(0);
    for (auto _ : state) {
        const marion::Volume volume = marion::readVolumeChannel(path);
        dims = volume.dims();
        benchmark::DoNotOptimize(volume.voxels<std::uint16_t>()[0]);
    }
    countVoxels(state, dims, 1);
}
BENCHMARK(BM_ReadLzwLabels)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ZeroedVolume(benchmark::State& state) {
    const glm::ivec3 dims(1024, 1024, 58);
    for (auto _ : state) {
        const marion::Volume volume(dims, marion::VoxelType::UInt8);
        benchmark::DoNotOptimize(volume.voxels<std::uint8_t>()[0]);
    }
    countVoxels(state, dims, 1);
}
BENCHMARK(BM_ZeroedVolume)->Unit(benchmark::kMillisecond)->UseRealTime();

} // namespace
