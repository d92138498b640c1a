#pragma once
// Render jobs (docs/stories.md, "Rendering a story to video"): a story
// rendered to an MP4 on the server's own workers, in the background, for the
// studio's export. One job runs at a time, the others wait in order. Its
// frames are rendered through the render service like a connection's, one at
// a time, and only in a pause of the interactive renders (none submitted for
// `idleGap` and a worker free), so that interactive frames keep their
// latency; each JPEG goes straight into ffmpeg (H.264, as marion-render
// --story makes it). A job renders the story and its presets as the presets
// folder held them when it started; a scene or shader reload mid-job goes on
// with the new code, which the job's state says. A finished video is kept
// for `retention`, then deleted with its job.

#include "ViewLibrary.h"

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <variant>

namespace marion::server {

class RenderService;

struct RenderJobLimits {
    int maxWidth = 4096;
    int maxHeight = 4096;
    double maxFps = 120.0;
    int maxFrames = 36000;    // ten minutes at 60 fps
    std::size_t maxJobs = 16; // waiting, running and kept
    int jpegQuality = 95;     // of the frames ffmpeg encodes
    std::chrono::seconds retention{3600};
    std::chrono::milliseconds idleGap{250}; // no interactive render submitted for this long
};

// An HTTP answer: status and JSON body (empty for 204).
struct JobAnswer {
    int status = 200;
    std::string body;
};

class RenderJobs {
public:
    using ServiceSource = std::function<std::shared_ptr<RenderService>()>;
    using LibrarySource = std::function<std::shared_ptr<const ViewLibrary>()>;

    // Jobs write into `folder` (created; emptied of earlier runs' files).
    RenderJobs(std::filesystem::path folder, RenderJobLimits limits, ServiceSource service,
               LibrarySource library);
    // stop()
    ~RenderJobs();
    RenderJobs(const RenderJobs&) = delete;
    RenderJobs& operator=(const RenderJobs&) = delete;

    // POST /api/render-jobs {"story", "width", "height", "fps"}: 202 {"id", ...}.
    [[nodiscard]] JobAnswer submit(std::string_view body);
    // GET /api/render-jobs: every job kept.
    [[nodiscard]] JobAnswer list() const;
    // GET /api/render-jobs/ID.
    [[nodiscard]] JobAnswer status(std::string_view id) const;
    // DELETE /api/render-jobs/ID: a waiting or running job stops and fails
    // "cancelled"; a finished one is deleted with its video.
    [[nodiscard]] JobAnswer cancel(std::string_view id);
    // GET /api/render-jobs/ID/video: the MP4's path when the job is done,
    // else the answer why not.
    [[nodiscard]] std::variant<std::filesystem::path, JobAnswer> video(std::string_view id) const;

    // Ends the running job ("the server stopped") and the runner; idempotent.
    void stop();

    // Whether ffmpeg can be started (looked up once, on PATH).
    [[nodiscard]] static bool ffmpegAvailable();

private:
    struct Job;
    void run(const std::stop_token& stop);
    void render(Job& job, const std::stop_token& stop);
    void sweep(); // under mMutex: jobs past their retention, deleted
    [[nodiscard]] std::string describe(const Job& job) const; // under mMutex

    std::filesystem::path mFolder;
    RenderJobLimits mLimits;
    ServiceSource mService;
    LibrarySource mLibrary;
    mutable std::mutex mMutex;
    std::condition_variable_any mWake;
    std::map<std::string, std::shared_ptr<Job>, std::less<>> mJobs;
    std::deque<std::shared_ptr<Job>> mQueue;
    std::uint64_t mCounter = 0;
    bool mStopped = false;
    std::jthread mRunner; // last: started once the rest exists
};

} // namespace marion::server
