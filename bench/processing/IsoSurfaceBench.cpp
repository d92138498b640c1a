// Surface processing costs: iso-surface extraction (MVoxel/s), Taubin
// smoothing and quadric simplification of million-triangle meshes. Inputs are
// procedural and built once, outside the timed loops.

#include <marion/processing/IsoSurface.h>
#include <marion/processing/MeshMeasures.h>
#include <marion/processing/MeshSimplification.h>
#include <marion/processing/MeshSmoothing.h>

#include <benchmark/benchmark.h>
#include <glm/geometric.hpp>
#include <glm/vec4.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

namespace marion {
namespace {

// 256 x 256 x 64 float voxels of 0.1 x 0.1 x 0.3 µm holding blurred blobs:
// a sum of 40 Gaussians (blurred points) of σ 0.6-1.4 µm, cut at 0.5.
Volume blobVolume() {
    const glm::ivec3 dims(256, 256, 64);
    const glm::vec3 voxel(0.1f, 0.1f, 0.3f);
    Volume volume(dims, VoxelType::Float32, voxel);
    std::array<glm::vec4, 40> blobs{};
    std::uint32_t seed = 12345u;
    const auto next = [&seed] {
        seed = seed * 1664525u + 1013904223u; // Numerical Recipes' LCG: fixed across platforms
        return static_cast<float>(seed >> 8) / 16777216.0f;
    };
    const glm::vec3 size = glm::vec3(dims) * voxel;
    for (glm::vec4& blob : blobs) {
        blob = glm::vec4(next() * size.x, next() * size.y, next() * size.z, 0.6f + 0.8f * next());
    }
    auto& voxels = volume.voxels<float>();
    for (int z = 0; z < dims.z; ++z) {
        for (int y = 0; y < dims.y; ++y) {
            for (int x = 0; x < dims.x; ++x) {
                const glm::vec3 p = glm::vec3(x, y, z) * voxel;
                float sum = 0.0f;
                for (const glm::vec4& blob : blobs) {
                    const glm::vec3 d = p - glm::vec3(blob);
                    sum += std::exp(-glm::dot(d, d) / (2.0f * blob.w * blob.w));
                }
                voxels[volume.index(x, y, z)] = sum;
            }
        }
    }
    return volume;
}

// The cell data's shape: 1024 x 1024 x 58 uint8 voxels of 0.0541 x 0.0541 x
// 0.29 µm holding a smooth irregular blob the size of a cell (a wobbly
// ellipsoid, 0..255 over about a micrometre, like a blurred mask), cut at 127.5.
Volume cellVolume() {
    const glm::ivec3 dims(1024, 1024, 58);
    const glm::vec3 voxel(0.0541f, 0.0541f, 0.29f);
    Volume volume(dims, VoxelType::UInt8, voxel);
    const glm::vec3 centre = glm::vec3(dims) * voxel * 0.5f;
    const glm::vec3 axes(22.0f, 18.0f, 6.5f);
    auto& voxels = volume.voxels<std::uint8_t>();
    for (int z = 0; z < dims.z; ++z) {
        for (int y = 0; y < dims.y; ++y) {
            for (int x = 0; x < dims.x; ++x) {
                const glm::vec3 p = glm::vec3(x, y, z) * voxel - centre;
                const float wobble = 0.08f * std::sin(0.31f * p.x + 0.17f * p.y) *
                                         std::cos(0.23f * p.y - 0.5f * p.z) +
                                     0.05f * std::sin(0.11f * p.x * p.y / 10.0f + 1.0f);
                const float distance = (1.0f + wobble - glm::length(p / axes)) * 15.0f; // ≈ µm
                const float value = std::clamp(127.5f + 127.5f * distance, 0.0f, 255.0f);
                voxels[volume.index(x, y, z)] = static_cast<std::uint8_t>(value + 0.5f);
            }
        }
    }
    return volume;
}

// About a million triangles of marching-tetrahedra output: a bumpy ball of
// 94 voxels radius on a 200^3 grid.
Mesh millionTriangleMesh() {
    const glm::ivec3 dims(200, 200, 200);
    Volume volume(dims, VoxelType::Float32, glm::vec3(0.05f));
    auto& voxels = volume.voxels<float>();
    const glm::vec3 centre = glm::vec3(dims) * 0.025f;
    for (int z = 0; z < dims.z; ++z) {
        for (int y = 0; y < dims.y; ++y) {
            for (int x = 0; x < dims.x; ++x) {
                const glm::vec3 d = glm::vec3(x, y, z) * 0.05f - centre;
                const float bumps = 0.2f * std::sin(3.0f * d.x) * std::sin(2.0f * d.y + d.z);
                voxels[volume.index(x, y, z)] = 4.5f + bumps - glm::length(d);
            }
        }
    }
    return extractIsoSurface(volume, 0.0f);
}

void reportExtraction(benchmark::State& state, const Volume& volume, std::size_t triangles) {
    state.counters["MVoxel/s"] = benchmark::Counter(
        static_cast<double>(volume.voxelCount()) * static_cast<double>(state.iterations()) / 1e6,
        benchmark::Counter::kIsRate);
    state.counters["triangles"] = static_cast<double>(triangles);
}

void BM_IsoSurfaceBlobs256x256x64(benchmark::State& state) {
    static const Volume volume = blobVolume();
    std::size_t triangles = 0;
    for (auto _ : state) {
        const Mesh mesh = extractIsoSurface(volume, 0.5f);
        triangles = mesh.triangleCount();
        benchmark::DoNotOptimize(mesh.indices.size());
    }
    reportExtraction(state, volume, triangles);
}
BENCHMARK(BM_IsoSurfaceBlobs256x256x64)->Unit(benchmark::kMillisecond);

void BM_IsoSurfaceCell1024x1024x58(benchmark::State& state) {
    static const Volume volume = cellVolume();
    std::size_t triangles = 0;
    for (auto _ : state) {
        const Mesh mesh = extractIsoSurface(volume, 127.5f);
        triangles = mesh.triangleCount();
        benchmark::DoNotOptimize(mesh.indices.size());
    }
    reportExtraction(state, volume, triangles);
}
BENCHMARK(BM_IsoSurfaceCell1024x1024x58)->Unit(benchmark::kMillisecond);

void BM_TaubinSmooth(benchmark::State& state) {
    static const Mesh input = millionTriangleMesh();
    const int iterations = static_cast<int>(state.range(0));
    for (auto _ : state) {
        state.PauseTiming();
        Mesh mesh = input;
        state.ResumeTiming();
        taubinSmooth(mesh, iterations);
        benchmark::DoNotOptimize(mesh.positions.size());
    }
    state.counters["triangles"] = static_cast<double>(input.triangleCount());
}
BENCHMARK(BM_TaubinSmooth)->Arg(5)->Unit(benchmark::kMillisecond);

void BM_SimplifyTo50k(benchmark::State& state) {
    static const Mesh input = millionTriangleMesh();
    std::size_t triangles = 0;
    for (auto _ : state) {
        const Mesh mesh = simplifyMesh(input, 50000);
        triangles = mesh.triangleCount();
        benchmark::DoNotOptimize(mesh.indices.size());
    }
    state.counters["input triangles"] = static_cast<double>(input.triangleCount());
    state.counters["triangles"] = static_cast<double>(triangles);
}
BENCHMARK(BM_SimplifyTo50k)->Unit(benchmark::kMillisecond);

void BM_MeasureMesh(benchmark::State& state) {
    static const Mesh input = millionTriangleMesh();
    for (auto _ : state) {
        benchmark::DoNotOptimize(measureMesh(input).areaUm2);
    }
    state.counters["triangles"] = static_cast<double>(input.triangleCount());
}
BENCHMARK(BM_MeasureMesh)->Unit(benchmark::kMillisecond);

// What GpuMesh pays once per upload to know whether back faces may be culled.
void BM_ClosedWinding(benchmark::State& state) {
    static const Mesh input = millionTriangleMesh();
    MeshWinding winding = MeshWinding::Unknown;
    for (auto _ : state) {
        winding = closedWinding(input);
        benchmark::DoNotOptimize(winding);
    }
    state.counters["triangles"] = static_cast<double>(input.triangleCount());
    state.counters["outward"] = winding == MeshWinding::Outward ? 1.0 : 0.0;
}
BENCHMARK(BM_ClosedWinding)->Unit(benchmark::kMillisecond);

} // namespace
} // namespace marion
