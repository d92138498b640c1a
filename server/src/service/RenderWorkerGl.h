#pragma once
// What a render worker's GL thread owns (RenderWorker.cpp renders in it,
// RenderWorkerSwaps.cpp builds and swaps it): the context, the renderer
// serving, the one a render-scene swap prepares, and the read-back ring.

#include "RenderWorker.h"

#include <marion/codec/ImageCodec.h>
#include <marion/composite/Reprojection.h>
#include <marion/gl/Context.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scene/FrameRenderer.h>
#include <marion/scene/Scene.h>

#include <chrono>
#include <cstddef>
#include <memory>
#include <optional>

namespace marion::server {

using WorkerClock = std::chrono::steady_clock;

[[nodiscard]] inline double millisecondsSince(WorkerClock::time_point start,
                                              WorkerClock::time_point end = WorkerClock::now()) {
    return std::chrono::duration<double, std::milli>(end - start).count();
}

// A renderer built and warmed up: the scene code it came from, the data it
// renders, its own resources and the frame renderer over it. Members are
// declared (so destroyed) after what they use, and replaced in the
// reverse order for the same reason.
struct RenderWorker::Prepared {
    std::shared_ptr<const RenderScene> scene;
    std::shared_ptr<const CellData> cell;
    std::unique_ptr<ResourceManager> resources;
    std::unique_ptr<SceneRenderer> renderer;
    std::unique_ptr<FrameRenderer> frameRenderer;  // presets, scaling, framing cameras
    std::unique_ptr<FrameReprojector> reprojector; // with reprojection on only

    Prepared() = default;
    Prepared(Prepared&&) noexcept = default;
    Prepared& operator=(Prepared&& other) noexcept {
        reprojector = std::move(other.reprojector);
        frameRenderer = std::move(other.frameRenderer);
        renderer = std::move(other.renderer);
        resources = std::move(other.resources);
        cell = std::move(other.cell);
        scene = std::move(other.scene);
        return *this;
    }
    Prepared(const Prepared&) = delete;
    Prepared& operator=(const Prepared&) = delete;
    ~Prepared() = default;
};

// Everything that lives in the worker's context, destroyed on its thread in
// reverse order of creation.
struct RenderWorker::GlState {
    // Read-back ring: one slot being encoded, one being filled, one spare.
    static constexpr std::size_t READBACK_SLOTS = 3;

    Context context;
    Prepared current;             // the renderer serving
    std::optional<Prepared> next; // a render-scene swap's, until decided
    PixelReadback readback{READBACK_SLOTS};
    JpegEncoder warpEncoder; // warps are encoded on the GL thread (execute(Warp))

    explicit GlState(int device)
        : context(ContextOptions{.device = device, .debug = {}}) {}

    [[nodiscard]] SceneRenderer& renderer() const { return *current.renderer; }
    [[nodiscard]] FrameRenderer& frameRenderer() const { return *current.frameRenderer; }
    [[nodiscard]] const CellData& cell() const { return *current.cell; }
};

} // namespace marion::server
