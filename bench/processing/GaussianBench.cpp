// Gaussian smoothing on a 256x256x64 volume: throughput in MVoxel/s for
// several sigmas, and what the kernel's truncation costs and gains (maximum
// error against a 6-sigma reference).
#include <marion/processing/Gaussian.h>

#include <benchmark/benchmark.h>

#include <cmath>

namespace {

marion::Volume noisyVolume() {
    marion::Volume volume({256, 256, 64}, marion::VoxelType::UInt16, {0.1f, 0.1f, 0.3f});
    auto& voxels = volume.voxels<std::uint16_t>();
    std::uint64_t state = 1;
    for (std::size_t i = 0; i < voxels.size(); ++i) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        voxels[i] = static_cast<std::uint16_t>(state >> 48);
    }
    return volume;
}

const marion::Volume& input() {
    static const marion::Volume volume = noisyVolume();
    return volume;
}

// sigma in voxels of x (the z sigma covers the same µm on 3x thicker slices).
void BM_Gaussian(benchmark::State& state) {
    const float sigmaUm = 0.1f * static_cast<float>(state.range(0));
    const double truncate = static_cast<double>(state.range(1));
    for (auto _ : state) {
        benchmark::DoNotOptimize(
            marion::gaussianBlur(input(), glm::vec3(sigmaUm), {.truncate = truncate}).voxelCount());
    }
    const double voxels = static_cast<double>(input().voxelCount());
    state.counters["MVoxel/s"] = benchmark::Counter(
        voxels * 1e-6 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
    // Accuracy of the truncated kernel, against a 6-sigma one.
    const marion::Volume result =
        marion::gaussianBlur(input(), glm::vec3(sigmaUm), {.truncate = truncate});
    const marion::Volume reference =
        marion::gaussianBlur(input(), glm::vec3(sigmaUm), {.truncate = 6.0});
    double worst = 0.0;
    for (std::size_t i = 0; i < result.voxelCount(); i += 7) {
        worst = std::max(worst, std::abs(double(result.voxels<float>()[i]) -
                                         double(reference.voxels<float>()[i])));
    }
    state.counters["max_err_of_65535"] = worst;
}
BENCHMARK(BM_Gaussian)
    ->ArgsProduct({{1, 2, 4}, {3, 4}})
    ->ArgNames({"sigma_vox", "truncate"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

} // namespace
