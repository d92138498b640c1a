#include "RenderJobs.h"
#include "RenderService.h"

#include <marion/core/FileIo.h>
#include <marion/scene/QualityPreset.h>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <random>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

extern char** environ;

namespace marion::server {

using nlohmann::json;

namespace {

constexpr auto FRAME_TIMEOUT = std::chrono::minutes(2); // one frame, rendered and encoded
constexpr int MAX_RETRIES = 100;                        // of a frame refused as overloaded

JobAnswer answer(int status, const json& body) {
    return {status, body.dump(-1, ' ', false, json::error_handler_t::replace) + "\n"};
}

JobAnswer refusal(int status, std::string_view code, const std::string& message) {
    return answer(status, {{"error", code}, {"message", message}});
}

std::string isoTime(std::chrono::system_clock::time_point time) {
    const std::time_t seconds = std::chrono::system_clock::to_time_t(time);
    std::tm utc{};
    gmtime_r(&seconds, &utc);
    char text[32];
    std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
    return text;
}

std::string randomId() {
    std::random_device device;
    std::uniform_int_distribution<unsigned> digit(0, 15);
    std::string id;
    for (int i = 0; i < 16; ++i) {
        id += "0123456789abcdef"[digit(device)];
    }
    return id;
}

// ffmpeg reading JPEGs on its stdin into an H.264 MP4 (the settings of
// marion-render --story), its messages in a log file.
class FfmpegPipe {
public:
    FfmpegPipe(const std::filesystem::path& video, const std::filesystem::path& log, double fps) {
        int fds[2];
        if (::pipe2(fds, O_CLOEXEC) != 0) {
            throw std::runtime_error(std::string("cannot make a pipe: ") + std::strerror(errno));
        }
        char rate[32];
        std::snprintf(rate, sizeof rate, "%g", fps);
        std::vector<std::string> args = {"ffmpeg",      "-y",
                                         "-loglevel",   "error",
                                         "-f",          "image2pipe",
                                         "-framerate",  rate,
                                         "-c:v",        "mjpeg",
                                         "-i",          "pipe:0",
                                         "-vf",         "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                                         "-c:v",        "libx264",
                                         "-pix_fmt",    "yuv420p",
                                         "-movflags",   "+faststart",
                                         "-f",          "mp4",
                                         video.string()};
        std::vector<char*> argv;
        for (std::string& arg : args) {
            argv.push_back(arg.data());
        }
        argv.push_back(nullptr);
        posix_spawn_file_actions_t actions;
        posix_spawn_file_actions_init(&actions);
        posix_spawn_file_actions_adddup2(&actions, fds[0], 0);
        posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
        posix_spawn_file_actions_addopen(&actions, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                         0644);
        const int error = ::posix_spawnp(&mPid, "ffmpeg", &actions, nullptr, argv.data(), environ);
        posix_spawn_file_actions_destroy(&actions);
        ::close(fds[0]);
        if (error != 0) {
            ::close(fds[1]);
            throw std::runtime_error(std::string("cannot start ffmpeg: ") + std::strerror(error));
        }
        mInput = fds[1];
    }

    ~FfmpegPipe() { kill(); }
    FfmpegPipe(const FfmpegPipe&) = delete;
    FfmpegPipe& operator=(const FfmpegPipe&) = delete;

    // False when ffmpeg is gone (it failed; its log says why).
    bool write(const std::vector<std::uint8_t>& bytes) {
        return !writeAll(mInput, bytes); // EPIPE: the job's thread blocks SIGPIPE
    }

    // Ends the input and waits: ffmpeg's exit code (-1: killed by a signal).
    int finish() {
        closeInput();
        return waitForExit();
    }

    void kill() {
        closeInput();
        if (mPid > 0) {
            ::kill(mPid, SIGKILL);
            (void)waitForExit();
        }
    }

private:
    void closeInput() {
        if (mInput >= 0) {
            ::close(mInput);
            mInput = -1;
        }
    }

    int waitForExit() {
        if (mPid <= 0) {
            return mCode;
        }
        int status = 0;
        while (::waitpid(mPid, &status, 0) < 0 && errno == EINTR) {
        }
        mPid = -1;
        mCode = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        return mCode;
    }

    pid_t mPid = -1;
    int mInput = -1;
    int mCode = -1;
};

} // namespace

// Named, not file-local: a job (RenderJobs::Job) holds one.
namespace render_jobs {

// The answer to one job frame, from the render service's threads.
class JobFrameSink final : public FrameSink {
public:
    struct Answer {
        SharedJpeg jpeg;     // a frame
        std::string message; // else the text answer (an error, "dropped")
    };

    void sendFrame(std::string, SharedJpeg jpeg) override { put({std::move(jpeg), {}}); }
    void sendText(std::string message) override { put({nullptr, std::move(message)}); }

    // The next answer, or none within `timeout` or once `stop` is asked for.
    std::optional<Answer> wait(std::chrono::steady_clock::duration timeout,
                               const std::stop_token& stop, const std::atomic<bool>& cancelled) {
        std::unique_lock lock(mMutex);
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        while (!mAnswer) {
            if (stop.stop_requested() || cancelled.load() ||
                mWake.wait_until(lock, deadline) == std::cv_status::timeout) {
                break;
            }
        }
        std::optional<Answer> answer = std::move(mAnswer);
        mAnswer.reset();
        return answer;
    }

    void wake() { mWake.notify_all(); }

private:
    void put(Answer answer) {
        {
            const std::lock_guard lock(mMutex);
            mAnswer = std::move(answer);
        }
        mWake.notify_all();
    }

    std::mutex mMutex;
    std::condition_variable mWake;
    std::optional<Answer> mAnswer;
};

} // namespace render_jobs

using render_jobs::JobFrameSink;

struct RenderJobs::Job {
    std::string id;
    std::string story;
    int width = 0;
    int height = 0;
    double fps = 0.0;
    int frames = 0;
    double duration = 0.0;
    std::shared_ptr<const ViewLibrary> library; // the story and presets as they were
    // Guarded by RenderJobs::mMutex:
    std::string state = "queued";
    std::string error;
    int framesDone = 0;
    std::chrono::system_clock::time_point created;
    std::optional<std::chrono::system_clock::time_point> started;
    std::optional<std::chrono::system_clock::time_point> finished;
    std::chrono::steady_clock::time_point finishedSteady;
    double renderSeconds = 0.0;                      // from the first frame to the video
    std::vector<std::pair<int, std::string>> scenes; // (first frame, scene version)
    std::uintmax_t videoBytes = 0;
    std::filesystem::path video;
    std::atomic<bool> cancelled{false};
    std::shared_ptr<JobFrameSink> sink = std::make_shared<JobFrameSink>();
};

bool RenderJobs::ffmpegAvailable() {
    static const bool available = [] {
        const char* path = std::getenv("PATH");
        std::string_view rest = path != nullptr ? path : "";
        while (true) {
            const std::size_t colon = rest.find(':');
            const std::filesystem::path candidate =
                std::filesystem::path(std::string(rest.substr(0, colon))) / "ffmpeg";
            if (::access(candidate.c_str(), X_OK) == 0) {
                return true;
            }
            if (colon == std::string_view::npos) {
                return false;
            }
            rest.remove_prefix(colon + 1);
        }
    }();
    return available;
}

RenderJobs::RenderJobs(std::filesystem::path folder, RenderJobLimits limits, ServiceSource service,
                       LibrarySource library)
    : mFolder(std::move(folder))
    , mLimits(limits)
    , mService(std::move(service))
    , mLibrary(std::move(library)) {
    std::filesystem::create_directories(mFolder);
    // What an earlier run left here is no job of this one.
    std::error_code ignored;
    for (const auto& entry : std::filesystem::directory_iterator(mFolder, ignored)) {
        if (entry.path().filename().string().starts_with("job-")) {
            std::filesystem::remove_all(entry.path(), ignored);
        }
    }
    mRunner = std::jthread([this](const std::stop_token& stop) { run(stop); });
}

RenderJobs::~RenderJobs() {
    stop();
}

void RenderJobs::stop() {
    {
        const std::lock_guard lock(mMutex);
        if (mStopped) {
            return;
        }
        mStopped = true;
    }
    mRunner.request_stop();
    mWake.notify_all();
    {
        const std::lock_guard lock(mMutex);
        for (const auto& [id, job] : mJobs) {
            job->sink->wake();
        }
    }
    if (mRunner.joinable()) {
        mRunner.join();
    }
}

JobAnswer RenderJobs::submit(std::string_view body) {
    json request;
    try {
        request = json::parse(body);
    } catch (const json::exception& error) {
        return refusal(400, "bad_body", std::string("the body is not valid JSON: ") + error.what());
    }
    if (!request.is_object()) {
        return refusal(400, "bad_body", R"(the body is {"story", "width", "height", "fps"})");
    }
    const auto integer = [&](const char* field, int low, int high) -> std::optional<int> {
        const auto it = request.find(field);
        if (it == request.end() || !it->is_number_integer() || it->get<long long>() < low ||
            it->get<long long>() > high) {
            return std::nullopt;
        }
        return static_cast<int>(it->get<long long>());
    };
    const auto story = request.find("story");
    if (story == request.end() || !story->is_string() || story->get<std::string>().empty()) {
        return refusal(400, "bad_body", "\"story\" must name a story of the presets folder");
    }
    const std::optional<int> width = integer("width", 16, mLimits.maxWidth);
    const std::optional<int> height = integer("height", 16, mLimits.maxHeight);
    if (!width || !height) {
        return refusal(400, "bad_body",
                       "\"width\" and \"height\" must be whole pixels, 16.." +
                           std::to_string(mLimits.maxWidth) + " by 16.." +
                           std::to_string(mLimits.maxHeight));
    }
    const auto fpsField = request.find("fps");
    if (fpsField == request.end() || !fpsField->is_number() ||
        !(fpsField->get<double>() >= 1.0 && fpsField->get<double>() <= mLimits.maxFps)) {
        char text[64];
        std::snprintf(text, sizeof text, "%g", mLimits.maxFps);
        return refusal(400, "bad_body", std::string("\"fps\" must be a number 1..") + text);
    }
    const double fps = fpsField->get<double>();
    if (!ffmpegAvailable()) {
        return refusal(503, "no_ffmpeg", "this server cannot make videos: no ffmpeg on its PATH");
    }
    const std::shared_ptr<const ViewLibrary> library = mLibrary();
    const std::string name = story->get<std::string>();
    const Story* found = library ? library->story(name) : nullptr;
    if (found == nullptr) {
        return refusal(404, "unknown_story",
                       library ? "no story \"" + name + "\" in the presets folder"
                               : "this server has no presets folder (--presets)");
    }
    const double duration = found->duration();
    const double count = std::floor(duration * fps + 1e-9) + 1.0;
    if (count > mLimits.maxFrames) {
        return refusal(400, "too_long",
                       "\"" + name + "\" at " + std::to_string(fps) + " fps is " +
                           std::to_string(static_cast<long long>(count)) +
                           " frames; a job renders at most " + std::to_string(mLimits.maxFrames));
    }
    auto job = std::make_shared<Job>();
    job->story = name;
    job->width = *width;
    job->height = *height;
    job->fps = fps;
    job->frames = static_cast<int>(count);
    job->duration = duration;
    job->library = library;
    job->created = std::chrono::system_clock::now();
    const std::lock_guard lock(mMutex);
    if (mStopped) {
        return refusal(503, "shutting_down", "the server is stopping");
    }
    sweep();
    if (mJobs.size() >= mLimits.maxJobs) {
        return refusal(429, "too_many_jobs",
                       "the server keeps " + std::to_string(mLimits.maxJobs) +
                           " jobs at most: wait for some to finish, or delete finished ones");
    }
    job->id = randomId();
    mJobs.emplace(job->id, job);
    mQueue.push_back(job);
    spdlog::info("render job {}: \"{}\" {}x{} at {} fps, {} frames", job->id, name, *width, *height,
                 fps, job->frames);
    mWake.notify_all();
    return {202, describe(*job)};
}

JobAnswer RenderJobs::list() const {
    const std::lock_guard lock(mMutex);
    json jobs = json::array();
    for (const auto& [id, job] : mJobs) {
        jobs.push_back(json::parse(describe(*job)));
    }
    return answer(200, {{"jobs", jobs}});
}

JobAnswer RenderJobs::status(std::string_view id) const {
    const std::lock_guard lock(mMutex);
    const auto it = mJobs.find(id);
    if (it == mJobs.end()) {
        return refusal(404, "unknown_job",
                       "no render job " + std::string(id) + " (finished ones are kept for " +
                           std::to_string(mLimits.retention.count()) + " s)");
    }
    return {200, describe(*it->second)};
}

JobAnswer RenderJobs::cancel(std::string_view id) {
    std::unique_lock lock(mMutex);
    const auto it = mJobs.find(id);
    if (it == mJobs.end()) {
        return refusal(404, "unknown_job", "no render job " + std::string(id));
    }
    const std::shared_ptr<Job> job = it->second;
    if (job->state == "done" || job->state == "failed") {
        std::error_code ignored;
        std::filesystem::remove_all(mFolder / ("job-" + job->id), ignored);
        mJobs.erase(it);
        return {204, {}};
    }
    job->cancelled.store(true);
    if (job->state == "queued") {
        std::erase(mQueue, job);
        job->state = "failed";
        job->error = "cancelled";
        job->finished = std::chrono::system_clock::now();
        job->finishedSteady = std::chrono::steady_clock::now();
    }
    job->sink->wake();
    spdlog::info("render job {}: cancelled", job->id);
    return {200, describe(*job)};
}

std::variant<std::filesystem::path, JobAnswer> RenderJobs::video(std::string_view id) const {
    const std::lock_guard lock(mMutex);
    const auto it = mJobs.find(id);
    if (it == mJobs.end()) {
        return refusal(404, "unknown_job", "no render job " + std::string(id));
    }
    if (it->second->state != "done") {
        return refusal(409, "not_done",
                       "render job " + std::string(id) + " is " + it->second->state +
                           ": its video is there once it is done");
    }
    return it->second->video;
}

void RenderJobs::sweep() {
    const auto now = std::chrono::steady_clock::now();
    for (auto it = mJobs.begin(); it != mJobs.end();) {
        const Job& job = *it->second;
        if ((job.state == "done" || job.state == "failed") &&
            now - job.finishedSteady > mLimits.retention) {
            std::error_code ignored;
            std::filesystem::remove_all(mFolder / ("job-" + job.id), ignored);
            spdlog::info("render job {}: deleted after {} s", job.id, mLimits.retention.count());
            it = mJobs.erase(it);
        } else {
            ++it;
        }
    }
}

std::string RenderJobs::describe(const Job& job) const {
    const bool running = job.state == "running";
    const double progress = job.state == "done" ? 1.0
                            : job.frames > 0
                                ? std::min(0.999, static_cast<double>(job.framesDone) / job.frames)
                                : 0.0;
    json scenes = json::array();
    for (const auto& [frame, version] : job.scenes) {
        scenes.push_back({{"from_frame", frame}, {"version", version}});
    }
    json note = nullptr;
    if (job.scenes.size() > 1) {
        note = "the render scene or shaders were reloaded during the job: it went on with the "
               "new code from frame " +
               std::to_string(job.scenes.back().first);
    }
    json expires = nullptr;
    if (job.finished) {
        const auto left =
            mLimits.retention - std::chrono::duration_cast<std::chrono::seconds>(
                                    std::chrono::steady_clock::now() - job.finishedSteady);
        expires = std::max<long long>(0, left.count());
    }
    return json{{"id", job.id},
                {"story", job.story},
                {"width", job.width},
                {"height", job.height},
                {"fps", job.fps},
                {"duration", job.duration},
                {"frames", job.frames},
                {"frames_done", job.framesDone},
                {"state", job.state},
                {"progress", progress},
                {"error", job.error.empty() ? json(nullptr) : json(job.error)},
                {"created", isoTime(job.created)},
                {"started", job.started ? json(isoTime(*job.started)) : json(nullptr)},
                {"finished", job.finished ? json(isoTime(*job.finished)) : json(nullptr)},
                {"render_fps", job.renderSeconds > 0 && !running
                                   ? json(job.framesDone / job.renderSeconds)
                                   : json(nullptr)},
                {"scenes", scenes},
                {"note", note},
                {"video_bytes", job.state == "done" ? json(job.videoBytes) : json(nullptr)},
                {"expires_in_s", expires}}
        .dump(-1, ' ', false, json::error_handler_t::replace);
}

void RenderJobs::run(const std::stop_token& stop) {
    // A write to ffmpeg after it died is EPIPE here, not a signal to the server.
    sigset_t pipe;
    sigemptyset(&pipe);
    sigaddset(&pipe, SIGPIPE);
    pthread_sigmask(SIG_BLOCK, &pipe, nullptr);
    while (!stop.stop_requested()) {
        std::shared_ptr<Job> job;
        {
            std::unique_lock lock(mMutex);
            mWake.wait_for(lock, stop, std::chrono::seconds(10), [&] { return !mQueue.empty(); });
            sweep();
            if (stop.stop_requested() || mQueue.empty()) {
                continue;
            }
            job = mQueue.front();
            mQueue.pop_front();
            job->state = "running";
            job->started = std::chrono::system_clock::now();
        }
        render(*job, stop);
    }
    // Whatever still waits ends with the server.
    const std::lock_guard lock(mMutex);
    for (const std::shared_ptr<Job>& waiting : mQueue) {
        waiting->state = "failed";
        waiting->error = "the server stopped before it ran";
    }
    mQueue.clear();
}

void RenderJobs::render(Job& job, const std::stop_token& stop) {
    const std::filesystem::path folder = mFolder / ("job-" + job.id);
    const std::filesystem::path partial = folder / "video.mp4.partial";
    const std::filesystem::path video = folder / (job.story + ".mp4");
    const auto begin = std::chrono::steady_clock::now();
    std::string failure;
    const auto finishAs = [&](const std::string& error) {
        const std::lock_guard lock(mMutex);
        job.state = error.empty() ? "done" : "failed";
        job.error = error;
        job.finished = std::chrono::system_clock::now();
        job.finishedSteady = std::chrono::steady_clock::now();
        job.renderSeconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
        if (error.empty()) {
            std::error_code ignored;
            job.video = video;
            job.videoBytes = std::filesystem::file_size(video, ignored);
        }
        spdlog::info("render job {}: {}{}", job.id, job.state,
                     error.empty() ? "" : " (" + error + ")");
    };
    const auto abandoned = [&] {
        if (job.cancelled.load()) {
            return std::string("cancelled");
        }
        return stop.stop_requested() ? std::string("the server stopped") : std::string();
    };
    std::unique_ptr<FfmpegPipe> ffmpeg;
    try {
        std::filesystem::create_directories(folder);
        ffmpeg = std::make_unique<FfmpegPipe>(partial, folder / "ffmpeg.log", job.fps);
    } catch (const std::exception& error) {
        finishAs(error.what());
        return;
    }
    const auto mailbox = std::make_shared<RenderMailbox>(job.sink);
    const QualityPreset high = parseQualityPreset("high");
    for (int i = 0; i < job.frames && failure.empty(); ++i) {
        int retries = 0;
        while (failure.empty()) {
            // Wait for a pause of the interactive renders and a free worker.
            std::shared_ptr<RenderService> service;
            while (true) {
                if (failure = abandoned(); !failure.empty()) {
                    break;
                }
                service = mService();
                if (service && service->ready() && service->idleWorkers() > 0 &&
                    std::chrono::steady_clock::now() - service->lastInteractive() >=
                        mLimits.idleGap) {
                    break;
                }
                std::unique_lock lock(mMutex);
                mWake.wait_for(lock, stop, std::chrono::milliseconds(10), [] { return false; });
            }
            if (!failure.empty()) {
                break;
            }
            RenderMessage message;
            message.id = static_cast<std::uint64_t>(i) + 1;
            message.width = job.width;
            message.height = job.height;
            message.quality = mLimits.jpegQuality;
            message.preset = high;
            message.story = job.story;
            message.t = std::min(job.duration, i / job.fps);
            if (auto error = job.library->resolve(message)) {
                failure = "frame " + std::to_string(i) + ": " + error->message;
                break;
            }
            const std::string version = service->sceneVersion();
            {
                const std::lock_guard lock(mMutex);
                if (job.scenes.empty() || job.scenes.back().second != version) {
                    job.scenes.emplace_back(i, version);
                }
            }
            SubmitResult result = service->submitBackground(
                mailbox, {std::move(message), std::chrono::steady_clock::now(), {}});
            SharedJpeg jpeg;
            std::string text;
            if (result.cached) {
                jpeg = result.cached->jpeg;
            } else if (!result.accepted) {
                text = result.error ? errorJson(*result.error) : std::string("{}");
            } else if (auto got = job.sink->wait(FRAME_TIMEOUT, stop, job.cancelled)) {
                jpeg = std::move(got->jpeg);
                text = std::move(got->message);
            } else if (failure = abandoned(); failure.empty()) {
                failure = "frame " + std::to_string(i) + " was not answered in " +
                          std::to_string(FRAME_TIMEOUT.count()) + " min";
            }
            if (!failure.empty()) {
                break;
            }
            if (jpeg) {
                if (!ffmpeg->write(*jpeg)) {
                    failure = "ffmpeg stopped taking frames (see its log)";
                }
                break; // the next frame
            }
            // Refused: an overloaded or reloading service is tried again
            // after a moment; anything else ends the job with its reason.
            const json answer = json::parse(text, nullptr, false);
            const std::string code = answer.is_object() ? answer.value("code", "") : "";
            if ((code == "overloaded" || code == "not_ready") && ++retries <= MAX_RETRIES) {
                std::unique_lock lock(mMutex);
                mWake.wait_for(lock, stop, std::chrono::milliseconds(200), [] { return false; });
                continue;
            }
            failure = "frame " + std::to_string(i) + ": " +
                      (answer.is_object() ? answer.value("message", text) : text);
        }
        if (failure.empty()) {
            const std::lock_guard lock(mMutex);
            job.framesDone = i + 1;
        }
    }
    if (!failure.empty()) {
        ffmpeg->kill();
        std::error_code ignored;
        std::filesystem::remove(partial, ignored);
        finishAs(failure);
        return;
    }
    const int code = ffmpeg->finish();
    std::error_code error;
    if (code != 0) {
        std::string log;
        try {
            log = readFileText(folder / "ffmpeg.log");
        } catch (const std::exception&) {
        }
        finishAs("ffmpeg failed (exit " + std::to_string(code) + ")" +
                 (log.empty() ? "" : ": " + log.substr(0, 500)));
        return;
    }
    std::filesystem::rename(partial, video, error);
    finishAs(error ? "cannot keep the video: " + error.message() : "");
}

} // namespace marion::server
