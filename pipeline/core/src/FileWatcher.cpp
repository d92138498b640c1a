#include <marion/core/FileWatcher.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <stop_token>
#include <thread>

namespace marion {

void FileStamps::add(const std::filesystem::path& path) {
    std::error_code error;
    const std::filesystem::file_status status = std::filesystem::status(path, error);
    if (error || !std::filesystem::exists(status)) {
        mStamps[path] = {};
        return;
    }
    if (std::filesystem::is_directory(status)) {
        for (auto it = std::filesystem::recursive_directory_iterator(path, error);
             !error && it != std::filesystem::recursive_directory_iterator(); it.increment(error)) {
            std::error_code entry;
            if (it->is_regular_file(entry)) {
                mStamps[it->path()] = {it->file_size(entry), it->last_write_time(entry), !entry};
            }
        }
        mStamps[path] = {0, std::filesystem::last_write_time(path, error), true};
        return;
    }
    const std::uintmax_t size = std::filesystem::file_size(path, error);
    const std::filesystem::file_time_type time = std::filesystem::last_write_time(path, error);
    mStamps[path] = {size, time, !error};
}

void FileStamps::addFiles(const std::filesystem::path& folder, std::string_view extension) {
    std::error_code error;
    for (const auto& entry : std::filesystem::directory_iterator(folder, error)) {
        std::error_code entryError;
        if (entry.is_regular_file(entryError) && entry.path().native().ends_with(extension)) {
            add(entry.path());
        }
    }
}

struct FileWatcher::State {
    std::chrono::milliseconds interval;
    Stamp stamp;
    Changed changed;
    std::atomic<std::uint64_t> polls{0};
    std::mutex mutex;
    std::condition_variable_any wake; // only ever woken by a stop request
    std::jthread thread;              // last: stopped and joined first

    void run(const std::stop_token& stop, FileStamps handled) {
        FileStamps previous = handled;
        std::unique_lock lock(mutex);
        while (true) {
            (void)wake.wait_for(lock, stop, interval, [] { return false; });
            if (stop.stop_requested()) {
                return;
            }
            lock.unlock();
            FileStamps now = stamp();
            polls.fetch_add(1);
            if (now == previous && now != handled && !stop.stop_requested() && changed(now)) {
                handled = now;
            }
            previous = std::move(now);
            lock.lock();
        }
    }
};

FileWatcher::FileWatcher(std::chrono::milliseconds interval, Stamp stamp, Changed changed,
                         FileStamps handled)
    : mState(std::make_unique<State>()) {
    mState->interval = std::max(interval, std::chrono::milliseconds(1));
    mState->stamp = std::move(stamp);
    mState->changed = std::move(changed);
    mState->thread = std::jthread(
        [state = mState.get(), handled = std::move(handled)](const std::stop_token& stop) mutable {
            state->run(stop, std::move(handled));
        });
}

FileWatcher::~FileWatcher() {
    requestStop();
    // The jthread joins as State goes.
}

void FileWatcher::requestStop() noexcept {
    mState->thread.request_stop();
}

std::uint64_t FileWatcher::polls() const noexcept {
    return mState->polls.load();
}

} // namespace marion
