// FrameBench: what the first frame costs, and what accuracy costs in time.
//   BM_SphereFrame      tessellation level vs render + read-back time, with the
//                       geometric error of the silhouette in pixels
//   BM_JpegEncode       JPEG quality and DCT accuracy vs encode time, size, PSNR
//   BM_JpegEncodeEvery  one encode every N ms (a server at its frame rate)
//                       against back-to-back encodes of the same frame
//   BM_SphereFrameAuto  the automatic tessellation at four frame sizes
//   BM_ReadbackPbo      read-back through the persistently mapped PBO ring
//   BM_ReadbackClient   glReadPixels into client memory, the baseline
// Run: build/release/bench/marion-frame-bench --benchmark_counters_tabular=true

#include <marion/codec/ImageCodec.h>
#include <marion/data/Mesh.h>
#include <marion/gl/Context.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scene/SphereScene.h>

#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <thread>
#include <vector>

namespace {

std::unique_ptr<marion::Context> gContext;

marion::ShaderLibrary shaders() {
    return marion::ShaderLibrary(MARION_BENCH_SHADER_DIR);
}

void BM_SphereFrame(benchmark::State& state) {
    const int subdivisions = static_cast<int>(state.range(0));
    const marion::Extent size{640, 360};
    marion::ResourceManager resources(shaders());
    marion::SphereScene scene(resources, subdivisions);
    marion::PixelReadback readback(1);
    const marion::FrameRequest request{size, marion::SphereScene::defaultCamera()};
    for (auto _ : state) {
        const auto ticket = readback.start(scene.render(request));
        benchmark::DoNotOptimize(readback.wait(ticket).data);
        readback.release(ticket);
    }
    // The sphere's radius is a third of the frame height (SphereScene).
    const double radiusPixels = size.height / 3.0;
    state.counters["triangles"] = static_cast<double>(20u << (2 * subdivisions));
    state.counters["silhouette_err_px"] = marion::icosphereChordError(subdivisions) * radiusPixels;
    state.counters["fps"] =
        benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SphereFrame)->DenseRange(0, 7)->Unit(benchmark::kMillisecond)->UseRealTime();

// The automatic tessellation: as fine as each frame size needs for a
// silhouette within SphereScene::MAX_SILHOUETTE_ERROR_PX.
void BM_SphereFrameAuto(benchmark::State& state) {
    const marion::Extent size{static_cast<int>(state.range(0)), static_cast<int>(state.range(1))};
    marion::ResourceManager resources(shaders());
    marion::SphereScene scene(resources);
    marion::PixelReadback readback(1);
    const marion::FrameRequest request{size, marion::SphereScene::defaultCamera()};
    for (auto _ : state) {
        const auto ticket = readback.start(scene.render(request));
        benchmark::DoNotOptimize(readback.wait(ticket).data);
        readback.release(ticket);
    }
    const int level = scene.subdivisionsFor(request);
    state.counters["subdivisions"] = level;
    state.counters["silhouette_err_px"] = marion::icosphereChordError(level) * (size.height / 3.0);
}
BENCHMARK(BM_SphereFrameAuto)
    ->Args({320, 180})
    ->Args({640, 360})
    ->Args({1280, 720})
    ->Args({1920, 1080})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

marion::Image renderedFrame(marion::Extent size) {
    marion::ResourceManager resources(shaders());
    marion::SphereScene scene(resources, 6);
    return marion::readColour(scene.render({size, marion::SphereScene::defaultCamera()}));
}

void BM_JpegEncode(benchmark::State& state) {
    const int quality = static_cast<int>(state.range(0));
    const bool accurateDct = state.range(1) != 0;
    const marion::Image frame = renderedFrame({1280, 720});
    marion::JpegEncoder encoder;
    std::vector<std::uint8_t> jpeg;
    const marion::JpegSettings settings{quality, marion::ChromaSubsampling::S420, accurateDct};
    for (auto _ : state) {
        encoder.encode(frame.view(), settings, jpeg);
        benchmark::DoNotOptimize(jpeg.data());
    }
    state.counters["kbytes"] = static_cast<double>(jpeg.size()) / 1024.0;
    state.counters["psnr_db"] =
        marion::peakSignalToNoise(frame.view(), marion::decodeJpeg(jpeg).view());
    state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * 1280 * 720 * 4);
}
BENCHMARK(BM_JpegEncode)
    ->ArgsProduct({{50, 70, 85, 95}, {0, 1}})
    ->ArgNames({"quality", "accurate_dct"})
    ->Unit(benchmark::kMillisecond);

// The same frame (640x360 or 1280x720) encoded back to back (interval 0) or once every
// `interval` ms with the thread asleep in between, as the server's encoder
// thread is between frames: caches, TLB and branch predictors go cold, and the
// per-call cost rises over what a benchmark loop such as tjbench reports.
// `threads` > 1 cuts the frame into strips encoded at once, as the server's
// --encode-threads does; CPU is the whole process's (every strip's thread).
void BM_JpegEncodeEvery(benchmark::State& state) {
    const auto interval = std::chrono::milliseconds(state.range(0));
    const marion::Extent size{static_cast<int>(state.range(1)),
                              static_cast<int>(state.range(1) * 9 / 16)};
    const marion::Image frame = renderedFrame(size);
    marion::JpegEncoder encoder(static_cast<int>(state.range(2)));
    std::vector<std::uint8_t> jpeg;
    for (auto _ : state) {
        if (interval.count() > 0) {
            state.PauseTiming();
            std::this_thread::sleep_for(interval);
            state.ResumeTiming();
        }
        encoder.encode(frame.view(), {85, marion::ChromaSubsampling::S420, true}, jpeg);
        benchmark::DoNotOptimize(jpeg.data());
    }
    state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * size.width *
                            size.height * 4);
}
BENCHMARK(BM_JpegEncodeEvery)
    ->ArgsProduct({{0, 5, 50, 250}, {640, 1280}, {1, 2, 4}})
    ->ArgNames({"interval_ms", "width", "threads"})
    ->MeasureProcessCPUTime()
    ->UseRealTime()
    ->Iterations(40)
    ->Repetitions(3)
    ->ReportAggregatesOnly(true)
    ->Unit(benchmark::kMillisecond);

// An RGBA8 target of the benchmark's (width, height) arguments.
marion::RenderTarget readbackTarget(const benchmark::State& state) {
    const marion::Extent size{static_cast<int>(state.range(0)), static_cast<int>(state.range(1))};
    return {{{marion::TextureFormat::RGBA8}, std::nullopt, 1.0f}, size, "bench/readback"};
}

void countPixelBytes(benchmark::State& state, marion::Extent size) {
    state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * size.width *
                            size.height * 4);
}

void BM_ReadbackPbo(benchmark::State& state) {
    const marion::RenderTarget target = readbackTarget(state);
    marion::PixelReadback readback(2);
    for (auto _ : state) {
        const auto ticket = readback.start(target);
        benchmark::DoNotOptimize(readback.wait(ticket).data);
        readback.release(ticket);
    }
    countPixelBytes(state, target.size());
}
BENCHMARK(BM_ReadbackPbo)
    ->Args({640, 360})
    ->Args({1920, 1080})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

void BM_ReadbackClient(benchmark::State& state) {
    const marion::RenderTarget target = readbackTarget(state);
    const marion::Extent size = target.size();
    std::vector<std::uint8_t> pixels(static_cast<std::size_t>(size.width) *
                                     static_cast<std::size_t>(size.height) * 4);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, target.framebuffer().id());
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    for (auto _ : state) {
        glReadPixels(0, 0, size.width, size.height, GL_RGBA, GL_UNSIGNED_BYTE, pixels.data());
        benchmark::DoNotOptimize(pixels.data());
    }
    glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
    countPixelBytes(state, target.size());
}
BENCHMARK(BM_ReadbackClient)
    ->Args({640, 360})
    ->Args({1920, 1080})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

} // namespace

int main(int argc, char** argv) {
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) {
        return 1;
    }
    gContext = std::make_unique<marion::Context>();
    benchmark::AddCustomContext("marion_device", gContext->device().renderer);
    benchmark::AddCustomContext("marion_driver", gContext->device().driver);
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    gContext.reset();
    return 0;
}
