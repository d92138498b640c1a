#pragma once
// Watching files for a change that has settled: the one poll-and-settle loop
// behind every hot reload (view presets, scene plugins, shaders, a cell's
// data). Polling, not inotify: it sees files that are replaced by a rename,
// on network mounts and in bind-mounted folders alike.

#include <marion/core/Export.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string_view>

namespace marion {

// The size and modification time of a set of files: what a watcher compares.
class MARION_EXPORT FileStamps {
public:
    // `path`'s stamp; a folder adds every regular file below it (slice
    // folders, multiscale stores, shader trees) and itself; a missing path
    // is recorded as missing, so its coming back is a change too.
    void add(const std::filesystem::path& path);
    // The regular files directly in `folder` whose names end in `extension`
    // (the presets folder's *.json); nothing when the folder is missing.
    void addFiles(const std::filesystem::path& folder, std::string_view extension);

    [[nodiscard]] std::size_t size() const noexcept { return mStamps.size(); }
    bool operator==(const FileStamps&) const = default;

private:
    struct Stamp {
        std::uintmax_t size = 0;
        std::filesystem::file_time_type time{};
        bool exists = false;
        bool operator==(const Stamp&) const = default;
    };
    std::map<std::filesystem::path, Stamp> mStamps;
};

// Polls `stamp()` every `interval` on a thread of its own. When the stamps
// differ from those handled last and are the same as one poll before (the
// writer has finished: an editor saving, a linker writing a plugin, a
// microscope writing a stack), calls `changed(now)` on that thread. When it
// returns true the change is handled; false leaves it to the next poll (a
// server not ready for it yet). Stopping wakes the thread at once and joins
// it, after a `changed` call under way returns.
class MARION_EXPORT FileWatcher {
public:
    using Stamp = std::function<FileStamps()>;
    using Changed = std::function<bool(const FileStamps& now)>;

    // `handled`: the state the watched things were read in.
    FileWatcher(std::chrono::milliseconds interval, Stamp stamp, Changed changed,
                FileStamps handled);
    ~FileWatcher();
    FileWatcher(const FileWatcher&) = delete;
    FileWatcher& operator=(const FileWatcher&) = delete;

    // Asks the thread to stop and returns at once; the destructor joins it.
    void requestStop() noexcept;
    // Polls that saw the stamps (for tests that wait on the watcher).
    [[nodiscard]] std::uint64_t polls() const noexcept;

private:
    struct State;
    std::unique_ptr<State> mState;
};

} // namespace marion
