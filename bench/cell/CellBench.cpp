// CellBench: what the illustrative cell frame costs at 1280x720.
//   BM_CellFrame/<cell>/<frame>  one layer alone, the composite of the default
//                                layers, and the full illustrative frame
//                                (composite + ambient occlusion + fog; the same
//                                drawing every fibre vertex, without the level
//                                of detail; and with depth of field), rendered
//                                and read back; the
//                                GPU time of every layer, of the composite and
//                                of the effects from the frame's timer queries
//   BM_FibreScaling/<vertices>/<width>/<height>
//                                a metaball fibre layer of 16k..1M vertices
// Cells: "builtin" always; "cell06" (Allen hiPSC, ../shared/data) when present.
// The processed cells come from the default ProcessedCache, so only the first
// run pays for processing.
// Run: build/release/bench/marion-cell-bench --benchmark_counters_tabular=true

#include <marion/data/BuiltinCell.h>
#include <marion/data/ProcessedCache.h>
#include <marion/gl/Context.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/processing/CellProcessing.h>
#include <marion/scenes/CellScene.h>

#include <benchmark/benchmark.h>
#include <glm/geometric.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

namespace {

constexpr marion::Extent FRAME{1280, 720};

std::unique_ptr<marion::Context> gContext;

struct BenchCell {
    std::string name;
    std::shared_ptr<const marion::CellData> data;
};

// One frame configuration: which layers are visible and which effects run.
struct FrameSetup {
    std::string name;
    std::vector<std::string> layers; // empty: the schema's default visibility
    bool onlyLayers = false;         // hide every layer not in `layers`
    std::map<std::string, std::string> settings;
};

marion::ShaderLibrary shaders() {
    return marion::ShaderLibrary(MARION_BENCH_SHADER_DIR);
}

marion::ParameterSet parametersFor(const marion::CellScene& scene, const marion::CellData& cell,
                                   const FrameSetup& setup) {
    marion::ParameterSet parameters = scene.defaults();
    if (setup.onlyLayers) {
        for (const marion::CellLayer& layer : cell.layers) {
            const bool wanted = std::find(setup.layers.begin(), setup.layers.end(), layer.name) !=
                                setup.layers.end();
            parameters.setFromString(layer.name + ".visible", wanted ? "true" : "false");
        }
    }
    for (const auto& [name, value] : setup.settings) {
        parameters.setFromString(name, value);
    }
    return parameters;
}

// Renders and reads back frames of `cell` until the state stops; reports the
// mean GPU time per layer, of the composite and of the effects.
void renderFrames(benchmark::State& state, std::shared_ptr<const marion::CellData> cell,
                  const FrameSetup& setup, marion::Extent size) {
    marion::ResourceManager resources(shaders());
    marion::CellScene scene(resources, cell);
    const marion::ParameterSet parameters = parametersFor(scene, *cell, setup);
    const float aspect = static_cast<float>(size.width) / static_cast<float>(size.height);
    const marion::CellFrameRequest request{size, scene.framingCamera(40.0f, aspect)};
    marion::PixelReadback readback(1);
    marion::FrameReport report;
    // The first frame uploads the data and compiles the programs.
    readback.release(readback.start(scene.render(request, parameters, &report)));

    std::map<std::string, double> gpuMs;
    double passes = 0.0;
    for (auto _ : state) {
        const auto ticket = readback.start(scene.render(request, parameters, &report));
        benchmark::DoNotOptimize(readback.wait(ticket).data);
        readback.release(ticket);
        for (const marion::FrameReport::Pass& pass : report.passes) {
            const std::string group =
                !pass.layer.empty() ? pass.layer : (!pass.effect.empty() ? "effects" : pass.name);
            gpuMs[group] += std::max(0.0, pass.gpuMs);
        }
        passes = static_cast<double>(report.passes.size());
    }
    const double frames =
        static_cast<double>(std::max<benchmark::IterationCount>(state.iterations(), 1));
    for (const auto& [group, total] : gpuMs) {
        state.counters[group + "_ms"] = total / frames;
    }
    state.counters["passes"] = passes;
    state.counters["fps"] =
        benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// Random-walk fibres of 64 vertices (0.1 µm apart, as after Marion's
// up-sampling) spread through a 20 µm cell, `vertices` in total.
std::shared_ptr<const marion::CellData> syntheticFibres(std::size_t vertices) {
    auto fibres = std::make_shared<marion::FibreSet>();
    std::mt19937 rng(2018);
    std::uniform_real_distribution<float> start(-8.0f, 8.0f);
    std::normal_distribution<float> turn(0.0f, 0.25f);
    std::vector<glm::vec3> points;
    std::uint32_t id = 0;
    for (std::size_t made = 0; made < vertices;) {
        const std::size_t count = std::min<std::size_t>(64, vertices - made);
        glm::vec3 p(start(rng), start(rng), start(rng) * 0.5f);
        glm::vec3 direction = glm::normalize(glm::vec3(turn(rng), turn(rng), turn(rng)) + 1e-3f);
        points.clear();
        for (std::size_t i = 0; i < count; ++i) {
            points.push_back(p);
            direction = glm::normalize(direction + glm::vec3(turn(rng), turn(rng), turn(rng)));
            p += 0.1f * direction;
        }
        fibres->addFibre(id++, points);
        made += count;
    }
    auto cell = std::make_shared<marion::CellData>();
    cell->name = "fibres-" + std::to_string(vertices);
    cell->layers.push_back({"mitochondria", marion::LayerKind::Fibres, nullptr, fibres, nullptr,
                            "bench-fibres-" + std::to_string(vertices)});
    return cell;
}

std::vector<BenchCell> loadCells() {
    std::vector<BenchCell> cells;
    marion::ProcessedCache cache(marion::ProcessedCache::defaultDirectory());
    cells.push_back({"builtin", marion::processCell(marion::makeBuiltinCell().manifest, &cache)});
    const std::filesystem::path real =
        std::filesystem::path(MARION_SHARED_DATA_DIR) / "allen-hipsc-cell06/cell06.manifest.json";
    if (std::filesystem::exists(real)) {
        cells.push_back({"cell06", marion::processCell(marion::readManifest(real), &cache)});
    } else {
        std::cerr << "marion-cell-bench: " << real.string()
                  << " is absent; only the built-in cell is measured\n";
    }
    return cells;
}

void registerCellFrames(const std::vector<BenchCell>& cells) {
    for (const BenchCell& cell : cells) {
        std::vector<FrameSetup> setups;
        for (const marion::CellLayer& layer : cell.data->layers) {
            setups.push_back({layer.name, {layer.name}, true, {{layer.name + ".visible", "true"}}});
        }
        setups.push_back({"composite", {}, false, {}});
        setups.push_back({"illustrative",
                          {},
                          false,
                          {{"effects.ambient_occlusion", "0.6"}, {"effects.fog", "0.3"}}});
        // The same without the fibre level of detail: every centre-line
        // vertex drawn.
        FrameSetup everySphere{"illustrative-every-sphere",
                               {},
                               false,
                               {{"effects.ambient_occlusion", "0.6"}, {"effects.fog", "0.3"}}};
        for (const marion::CellLayer& layer : cell.data->layers) {
            if (layer.kind == marion::LayerKind::Fibres) {
                everySphere.settings[layer.name + ".lod_px"] = "0";
            }
        }
        setups.push_back(everySphere);
        setups.push_back({"illustrative+dof",
                          {},
                          false,
                          {{"effects.ambient_occlusion", "0.6"},
                           {"effects.fog", "0.3"},
                           {"effects.depth_of_field", "0.5"}}});
        for (const FrameSetup& setup : setups) {
            benchmark::RegisterBenchmark(("BM_CellFrame/" + cell.name + "/" + setup.name).c_str(),
                                         [data = cell.data, setup](benchmark::State& state) {
                                             renderFrames(state, data, setup, FRAME);
                                         })
                ->Unit(benchmark::kMillisecond)
                ->UseRealTime();
        }
    }
}

void registerFibreScaling() {
    for (const std::size_t vertices : {16384u, 65536u, 262144u, 1048576u}) {
        for (const marion::Extent size : {FRAME, marion::Extent{1920, 1080}}) {
            const std::string name = "BM_FibreScaling/" + std::to_string(vertices) + "/" +
                                     std::to_string(size.width) + "/" + std::to_string(size.height);
            benchmark::RegisterBenchmark(
                name.c_str(),
                [vertices, size](benchmark::State& state) {
                    const auto cell = syntheticFibres(vertices);
                    renderFrames(state, cell, {"fibres", {}, false, {}}, size);
                    state.counters["vertices"] = static_cast<double>(vertices);
                    state.counters["Mvertex/s"] =
                        benchmark::Counter(static_cast<double>(state.iterations()) *
                                               static_cast<double>(vertices) * 1e-6,
                                           benchmark::Counter::kIsRate);
                })
                ->Unit(benchmark::kMillisecond)
                ->UseRealTime();
        }
    }
}

} // namespace

int main(int argc, char** argv) {
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) {
        return 1;
    }
    gContext = std::make_unique<marion::Context>();
    benchmark::AddCustomContext("marion_device", gContext->device().renderer);
    benchmark::AddCustomContext("marion_driver", gContext->device().driver);
    const std::vector<BenchCell> cells = loadCells();
    registerCellFrames(cells);
    registerFibreScaling();
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    gContext.reset();
    return 0;
}
