#include <marion/processing/CellProcessing.h>
#include <marion/processing/LiveCell.h>

#include <spdlog/spdlog.h>

#include <condition_variable>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

namespace marion {
namespace {

// What the watcher compares: size and modification time of every watched
// path, and of every file inside a watched folder.
using Stamps =
    std::map<std::filesystem::path, std::pair<std::uintmax_t, std::filesystem::file_time_type>>;

void stamp(const std::filesystem::path& path, Stamps& stamps) {
    std::error_code ec;
    const auto status = std::filesystem::status(path, ec);
    if (ec || !std::filesystem::exists(status)) {
        stamps[path] = {std::uintmax_t(-1), {}};
        return;
    }
    if (std::filesystem::is_directory(status)) {
        for (const auto& entry : std::filesystem::directory_iterator(path, ec)) {
            if (entry.is_regular_file(ec)) {
                stamp(entry.path(), stamps);
            }
        }
        stamps[path] = {0, std::filesystem::last_write_time(path, ec)};
        return;
    }
    stamps[path] = {std::filesystem::file_size(path, ec),
                    std::filesystem::last_write_time(path, ec)};
}

} // namespace

struct LiveCell::State {
    std::filesystem::path manifestFile; // empty: built in code, nothing to watch
    Manifest manifest;
    std::unique_ptr<ProcessedCache> cache;
    LiveCellOptions options;

    mutable std::mutex dataMutex;
    std::shared_ptr<const CellData> data;
    std::optional<std::string> lastError;
    std::vector<std::function<void(const std::shared_ptr<const CellData>&)>> callbacks;

    std::mutex refreshMutex; // one re-processing at a time
    Stamps stamps;

    std::mutex watchMutex;
    std::condition_variable wake;
    bool stopping = false;
    std::thread watcher;

    [[nodiscard]] Stamps currentStamps() const {
        Stamps now;
        if (!manifestFile.empty()) {
            stamp(manifestFile, now);
        }
        for (const LayerSpec& layer : manifest.layers) {
            if (layer.source.kind != SourceKind::Memory) {
                stamp(layer.source.path, now);
            }
        }
        return now;
    }

    void install(std::unique_ptr<CellData> next) {
        std::vector<std::function<void(const std::shared_ptr<const CellData>&)>> notify;
        std::shared_ptr<const CellData> installed;
        {
            const std::lock_guard lock(dataMutex);
            next->version = data ? data->version + 1 : 1;
            data = std::move(next);
            installed = data;
            lastError.reset();
            notify = callbacks;
        }
        for (const auto& callback : notify) {
            callback(installed);
        }
    }
};

LiveCell::LiveCell(std::filesystem::path manifestFile, LiveCellOptions options)
    : mState(std::make_unique<State>()) {
    mState->manifestFile = std::move(manifestFile);
    mState->options = std::move(options);
    if (!mState->options.cacheDirectory.empty()) {
        mState->cache = std::make_unique<ProcessedCache>(mState->options.cacheDirectory);
    }
    mState->manifest = readManifest(mState->manifestFile);
    mState->stamps = mState->currentStamps();
    mState->install(processCell(mState->manifest, mState->cache.get()));
}

LiveCell::LiveCell(Manifest manifest, LiveCellOptions options)
    : mState(std::make_unique<State>()) {
    mState->options = std::move(options);
    if (!mState->options.cacheDirectory.empty()) {
        mState->cache = std::make_unique<ProcessedCache>(mState->options.cacheDirectory);
    }
    mState->manifest = std::move(manifest);
    mState->stamps = mState->currentStamps();
    mState->install(processCell(mState->manifest, mState->cache.get()));
}

LiveCell::~LiveCell() {
    {
        const std::lock_guard lock(mState->watchMutex);
        mState->stopping = true;
    }
    mState->wake.notify_all();
    if (mState->watcher.joinable()) {
        mState->watcher.join();
    }
}

std::shared_ptr<const CellData> LiveCell::current() const {
    const std::lock_guard lock(mState->dataMutex);
    return mState->data;
}

std::optional<std::string> LiveCell::lastError() const {
    const std::lock_guard lock(mState->dataMutex);
    return mState->lastError;
}

void LiveCell::onUpdate(std::function<void(const std::shared_ptr<const CellData>&)> callback) {
    const std::lock_guard lock(mState->dataMutex);
    mState->callbacks.push_back(std::move(callback));
}

bool LiveCell::refresh() {
    const std::lock_guard lock(mState->refreshMutex);
    State& s = *mState;
    Stamps now = s.currentStamps();
    if (now == s.stamps) {
        return false;
    }
    // Remember what was seen whatever happens next: a broken file is
    // reported once, and tried again only when it changes again.
    s.stamps = now;
    try {
        Manifest manifest = s.manifestFile.empty() ? s.manifest : readManifest(s.manifestFile);
        std::unique_ptr<CellData> cell = processCell(manifest, s.cache.get());
        s.manifest = std::move(manifest);
        s.stamps = s.currentStamps(); // the manifest may name other files now
        s.install(std::move(cell));
        spdlog::info("cell \"{}\" updated to version {}", s.manifest.name, current()->version);
        return true;
    } catch (const Error& error) {
        spdlog::error("cell update rejected, keeping version {}: {}", current()->version,
                      error.what());
        const std::lock_guard dataLock(s.dataMutex);
        s.lastError = error.what();
        return false;
    }
}

void LiveCell::startWatching() {
    if (mState->watcher.joinable()) {
        return;
    }
    mState->watcher = std::thread([this] {
        std::unique_lock lock(mState->watchMutex);
        while (!mState->stopping) {
            mState->wake.wait_for(lock, mState->options.pollInterval,
                                  [this] { return mState->stopping; });
            if (mState->stopping) {
                break;
            }
            lock.unlock();
            (void)refresh();
            lock.lock();
        }
    });
}

std::unique_ptr<LiveCell> makeBuiltinLiveCell(const BuiltinCellOptions& cell,
                                              LiveCellOptions options) {
    return std::make_unique<LiveCell>(makeBuiltinCell(cell).manifest, std::move(options));
}

} // namespace marion
