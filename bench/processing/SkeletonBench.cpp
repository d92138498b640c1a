// Skeletonisation of tubular masks on a 256x256x64 volume: thinning and
// tracing, in MVoxel/s of the whole grid, with the tube fraction reported.
#include <marion/processing/Skeleton.h>
#include <marion/processing/Threshold.h>

#include <benchmark/benchmark.h>
#include <glm/geometric.hpp>

#include <algorithm>
#include <cmath>

namespace {

// Random straight tubes of radius 1.6 voxels, like mitochondria at 0.1 µm.
marion::Volume tubes(int count) {
    marion::Volume mask({256, 256, 64}, marion::VoxelType::UInt8, glm::vec3(0.1f));
    auto& voxels = mask.voxels<std::uint8_t>();
    std::uint64_t state = 12345;
    const auto uniform = [&state] {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return static_cast<double>(state >> 11) * 0x1.0p-53;
    };
    for (int t = 0; t < count; ++t) {
        const glm::dvec3 a{uniform() * 256, uniform() * 256, 4 + uniform() * 56};
        const glm::dvec3 b =
            a + glm::dvec3(uniform() - 0.5, uniform() - 0.5, (uniform() - 0.5) * 0.3) * 60.0;
        const glm::ivec3 lo = glm::max(glm::ivec3(glm::min(a, b)) - 3, glm::ivec3(0));
        const glm::ivec3 hi = glm::min(glm::ivec3(glm::max(a, b)) + 3, glm::ivec3(255, 255, 63));
        for (int z = lo.z; z <= hi.z; ++z) {
            for (int y = lo.y; y <= hi.y; ++y) {
                for (int x = lo.x; x <= hi.x; ++x) {
                    const glm::dvec3 p(x, y, z);
                    const double s =
                        std::clamp(glm::dot(p - a, b - a) / glm::dot(b - a, b - a), 0.0, 1.0);
                    if (glm::length(p - (a + s * (b - a))) <= 1.6) {
                        voxels[mask.index(x, y, z)] = 1;
                    }
                }
            }
        }
    }
    return mask;
}

void BM_Skeletonize(benchmark::State& state) {
    const marion::Volume mask = tubes(static_cast<int>(state.range(0)));
    std::size_t fibres = 0;
    for (auto _ : state) {
        const marion::Volume skeleton = marion::skeletonize(mask);
        fibres = marion::traceSkeleton(skeleton, {.minSpurLengthUm = 0.3f}).fibreCount();
    }
    const double voxels = static_cast<double>(mask.voxelCount());
    state.counters["MVoxel/s"] = benchmark::Counter(
        voxels * 1e-6 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
    state.counters["tube_fraction"] = static_cast<double>(marion::countNonZero(mask)) / voxels;
    state.counters["fibres"] = static_cast<double>(fibres);
}
BENCHMARK(BM_Skeletonize)->Arg(100)->Arg(400)->Unit(benchmark::kMillisecond)->UseRealTime();

} // namespace
