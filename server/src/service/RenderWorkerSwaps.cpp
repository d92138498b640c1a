// What a worker's GL thread does between two frames: builds renderers and
// swaps them in (a new cell, a new render scene in two phases, recompiled
// shaders), and rebuilds the whole context after a GPU reset. The frames
// before a swap are rendered with the old state, the frames after with the
// new; whatever fails to build, the old state serves on.
#include "RenderWorker.h"
#include "RenderWorkerGl.h"

#include <spdlog/spdlog.h>

#include <string>
#include <thread>
#include <utility>

namespace marion::server {

namespace {

// Rebuilding a worker whose context was lost: tries before it is failed.
constexpr int REBUILD_ATTEMPTS = 3;

} // namespace

void RenderWorker::execute(std::unique_ptr<GlState>& gl, command::PrepareScene& request) {
    // Phase one of a render-scene reload: the new renderer is built and
    // warmed up beside the one serving.
    std::string error;
    if (gl) {
        try {
            const auto start = WorkerClock::now();
            gl->next = prepare(*gl, request.scene, gl->current.cell);
            spdlog::info("worker {}: new render scene built in {:.0f} ms", mIndex,
                         millisecondsSince(start));
        } catch (const std::exception& failure) {
            error = failure.what();
            gl->next.reset();
            spdlog::error("worker {}: the new render scene does not build, the old one serves "
                          "on: {}",
                          mIndex, error);
        }
    }
    {
        const std::lock_guard lock(mStatusMutex);
        mSceneError = error;
    }
    request.result.set_value(error.empty() ? ReloadResult::done() : ReloadResult::refused(error));
}

void RenderWorker::execute(std::unique_ptr<GlState>& gl, command::FinishScene& finish) {
    if (!gl || !gl->next) {
        return;
    }
    // Phase two, between two frames: the frames before were rendered by the
    // old code, the next by the new; the old renderer and its resources go
    // now.
    if (finish.commit) {
        gl->current = std::move(*gl->next);
        const std::lock_guard lock(mStatusMutex);
        ++mSceneReloads;
    }
    gl->next.reset();
}

void RenderWorker::execute(std::unique_ptr<GlState>& gl, command::SwapCell& swap) {
    if (!gl) {
        return;
    }
    try {
        gl->current = prepare(*gl, gl->current.scene, swap.cell);
        spdlog::info("worker {}: now rendering \"{}\" version {}", mIndex, swap.cell->name,
                     swap.cell->version);
    } catch (const std::exception& error) {
        spdlog::error("worker {}: could not load the reloaded cell, the old data serve on: {}",
                      mIndex, error.what());
    }
    if (gl->next) {
        // A render scene prepared for the old data waits for its decision:
        // it is rebuilt for the new data, so the swap does not bring the old
        // data back.
        try {
            gl->next = prepare(*gl, gl->next->scene, gl->current.cell);
        } catch (const std::exception& error) {
            spdlog::error("worker {}: the new render scene does not build for the reloaded "
                          "cell; the current one serves on: {}",
                          mIndex, error.what());
            gl->next.reset();
        }
    }
}

void RenderWorker::execute(std::unique_ptr<GlState>& gl, command::ReloadShaders& /*reload*/) {
    if (!gl) {
        return;
    }
    // Between frames: the frame before used the old programs, the next uses
    // the new ones, or the old ones if these do not build.
    std::string error;
    try {
        const auto start = WorkerClock::now();
        const std::size_t count = gl->current.resources->reloadPrograms();
        spdlog::info("worker {}: {} shader programs reloaded in {:.0f} ms", mIndex, count,
                     millisecondsSince(start));
    } catch (const std::exception& failure) {
        error = failure.what();
        spdlog::error("worker {}: shader reload failed, the previous programs serve on: {}", mIndex,
                      error);
    }
    const std::lock_guard lock(mStatusMutex);
    mShaderError = error;
    mShaderReloads += error.empty() ? 1u : 0u;
}

void RenderWorker::rebuild(std::unique_ptr<GlState>& gl) {
    const auto start = WorkerClock::now();
    const std::shared_ptr<const RenderScene> scene = gl->current.scene;
    const std::shared_ptr<const CellData> cell = gl->current.cell;
    // A render scene prepared and waiting for its commit is prepared again.
    const std::shared_ptr<const RenderScene> next = gl->next ? gl->next->scene : nullptr;
    // The encoder may still be reading frames read back before the loss
    // (they are in host memory): its slots come back first.
    waitForSlots(*gl, true);
    gl.reset(); // on a lost context, deleting its objects does nothing
    for (int attempt = 1;; ++attempt) {
        try {
            gl = std::make_unique<GlState>(mDevice);
            gl->current = prepare(*gl, scene, cell);
            if (next) {
                try {
                    gl->next = prepare(*gl, next, cell);
                } catch (const std::exception& error) {
                    spdlog::error("worker {}: the prepared render scene does not build on the "
                                  "new context: {}",
                                  mIndex, error.what());
                }
            }
            mResetNotification.store(gl->context.resetNotification());
            mRebuilds.fetch_add(1);
            spdlog::warn("worker {}: rebuilt after losing its context, in {:.0f} ms (a new "
                         "context, the data uploaded again)",
                         mIndex, millisecondsSince(start));
            return;
        } catch (const std::exception& error) {
            gl.reset();
            if (attempt == REBUILD_ATTEMPTS) {
                spdlog::error("worker {}: could not be rebuilt after losing its context ({} "
                              "tries): {}; it takes no more renders",
                              mIndex, attempt, error.what());
                {
                    const std::lock_guard lock(mStatusMutex);
                    mError =
                        std::string("lost its context and could not be rebuilt: ") + error.what();
                }
                mReady.store(false);
                mFailed.store(true);
                return;
            }
            spdlog::error("worker {}: rebuild try {} failed: {}; trying again", mIndex, attempt,
                          error.what());
            std::this_thread::sleep_for(std::chrono::seconds(attempt));
        }
    }
}

RenderWorker::Prepared RenderWorker::prepare(GlState& gl, std::shared_ptr<const RenderScene> scene,
                                             std::shared_ptr<const CellData> cell) {
    Prepared prepared;
    prepared.scene = std::move(scene);
    prepared.cell = std::move(cell);
    prepared.resources = std::make_unique<ResourceManager>(ShaderLibrary(mConfig.shaders));
    prepared.renderer = prepared.scene->createRenderer(*prepared.resources, prepared.cell);
    prepared.frameRenderer = std::make_unique<FrameRenderer>(*prepared.renderer, *prepared.cell);
    // One small 16:9 frame compiles the programs and uploads the data, so
    // neither the first client nor the first cost sample pays for it.
    const bool reprojects = mConfig.reprojects();
    const Extent warmUp{64, 36};
    const RenderedFrame frame = prepared.frameRenderer->render(
        {warmUp, std::nullopt, std::nullopt, reprojects}, prepared.renderer->defaults());
    if (reprojects) {
        // The warp's programs too, on this frame warped to its own camera.
        prepared.reprojector = std::make_unique<FrameReprojector>(*prepared.resources);
        const Camera& camera = prepared.frameRenderer->framingCamera(warmUp);
        const std::vector<std::uint16_t> depth =
            prepared.reprojector->encodeDepth(*frame.depth, frame.renderedSize, camera);
        const Image colour(warmUp.width, warmUp.height, PixelFormat::RGBA8);
        (void)prepared.reprojector->reproject({colour.view(), depth, frame.renderedSize, camera},
                                              camera, warmUp);
    }
    waitForFreeSlot(gl); // the encoder may still hold every slot
    const PixelReadback::Ticket ticket = gl.readback.start(*frame.target);
    (void)gl.readback.wait(ticket);
    gl.readback.release(ticket);
    return prepared;
}

} // namespace marion::server
