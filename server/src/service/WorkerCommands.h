#pragma once
// A render worker's inbox (RenderWorker): what other threads ask of its GL
// thread, as commands the GL thread pops and carries out one at a time, and
// the read-back slots its encoder has finished with.
//
// Commands wait in four lanes and the most urgent comes first:
//   1. frame boundaries: swap the cell, reload the shaders, prepare or
//      finish a render-scene swap, in the order they came;
//   2. warps of cached frames, provisional answers to renders that wait,
//      but at most WARPS_PER_RENDER in a row while a render waits, so the
//      exact frames still come under a stream of warps;
//   3. cost samples;
//   4. renders, one per connection's mailbox, in the order they came.
// So a swap asked for while renders wait is made before the next frame, and
// the samples a reload asks for next time the new state.

#include "ReloadResult.h"
#include "RenderService.h"

#include <marion/gl/PixelReadback.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <future>
#include <memory>
#include <mutex>
#include <optional>
#include <stop_token>
#include <variant>
#include <vector>

namespace marion::server {

namespace command {

// Render what `mailbox` holds when the worker takes it (RenderWorker::take).
struct Render {
    std::shared_ptr<RenderMailbox> mailbox;
};

// Time one frame for the cost table (RenderWorker::sample).
struct Sample {
    std::uint64_t mask = 0; // bit i: layer i visible
    int viewpoint = 0;      // of `viewpoints` evenly around the framing camera
    int viewpoints = 1;
    Extent size;
    std::vector<balancer::SettingValue> settings;
    std::promise<double> result; // ms to pixels in memory, or -1
};

// Answer the render `id` waiting in `mailbox` with `source` warped to the
// render's camera, while it waits for its exact frame (reprojection).
struct Warp {
    std::shared_ptr<RenderMailbox> mailbox;
    NearFrame source;
    Camera camera;
    FrameInfo frame; // the answer's header so far: id, size, cache, distance
    int quality = 85;
    std::chrono::steady_clock::time_point received;
    balancer::Dispatcher::Ticket ticket; // its time on the worker (Dispatcher::hold)
};

// Render `cell` from now on (RenderWorker::reload).
struct SwapCell {
    std::shared_ptr<const CellData> cell;
};

// Recompile every program from the shader files.
struct ReloadShaders {};

// Phase one of a render-scene swap: build and warm up a renderer of `scene`.
struct PrepareScene {
    std::shared_ptr<const RenderScene> scene;
    std::promise<ReloadResult> result;
};

// Phase two: the prepared renderer serves from now on (commit), or goes.
struct FinishScene {
    bool commit = false;
};

} // namespace command

using Command = std::variant<command::SwapCell, command::ReloadShaders, command::PrepareScene,
                             command::FinishScene, command::Warp, command::Sample, command::Render>;

class CommandQueue {
public:
    // Warps popped in a row, at most, while a render waits: with a warp a
    // third of a render's time, renders keep half the worker.
    static constexpr int WARPS_PER_RENDER = 2;

    // Queues `command` in its lane; false, and `command` dropped, once the
    // queue is closed. A cell swap replaces one still queued (only the
    // newest data are worth a swap); a shader reload is left out while a
    // cell swap or another reload waits, and a cell swap takes the place of
    // a waiting reload: the new cell's renderer compiles the files anew.
    [[nodiscard]] bool push(Command command);
    // The most urgent command; blocks until there is one. Empty once `stop`
    // is requested, whatever still waits.
    [[nodiscard]] std::optional<Command> pop(const std::stop_token& stop);
    // Whether a change of what renders the frames waits: a cell swap, a
    // shader reload or the commit of a render scene. A frame rendered now
    // shows the state before it.
    [[nodiscard]] bool swapWaiting() const;
    // Closes the queue (push() refuses from now on) and returns what it
    // still held, most urgent first.
    [[nodiscard]] std::vector<Command> close();

    // The encoder has finished with the read-back slot of `ticket`.
    void release(PixelReadback::Ticket ticket);
    // The slots released since the last call; with `wait`, blocks until
    // there is at least one.
    [[nodiscard]] std::vector<PixelReadback::Ticket> takeReleased(bool wait);

private:
    [[nodiscard]] std::deque<Command>& laneOf(const Command& command);

    mutable std::mutex mMutex;
    // Only the GL thread waits, for a command or a released slot.
    std::condition_variable_any mWake;
    std::deque<Command> mBoundaries;
    std::deque<Command> mWarps;
    int mWarpsInARow = 0;
    std::deque<Command> mSamples;
    std::deque<Command> mRenders;
    std::vector<PixelReadback::Ticket> mReleased;
    bool mClosed = false;
};

} // namespace marion::server
