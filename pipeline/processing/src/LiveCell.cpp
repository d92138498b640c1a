#include <marion/core/FileWatcher.h>
#include <marion/processing/CellProcessing.h>
#include <marion/processing/LiveCell.h>

#include <spdlog/spdlog.h>

#include <mutex>
#include <vector>

namespace marion {
namespace {

using Clock = std::chrono::steady_clock;

} // namespace

struct LiveCell::State {
    std::filesystem::path manifestFile; // empty: built in code, nothing to watch
    std::unique_ptr<ProcessedCache> cache;
    LiveCellOptions options;

    mutable std::mutex dataMutex;
    std::shared_ptr<const CellData> data;
    std::optional<std::string> lastError;
    std::vector<std::function<void(const std::shared_ptr<const CellData>&)>> callbacks;
    std::vector<std::function<void(const std::string&)>> errorCallbacks;
    std::uint64_t updates = 0;
    std::uint64_t failures = 0;
    double lastProcessMs = 0.0;

    // One (re-)processing at a time; guards the three below.
    std::mutex refreshMutex;
    Manifest manifest;
    FileStamps loaded; // of the version serving, or of the last attempt that failed

    std::mutex watchMutex;
    bool stopped = false; // stopWatching() was called: startWatching() starts nothing
    std::unique_ptr<FileWatcher> watcher; // last: stopped and joined before the rest goes

    // The manifest and every file or folder it names.
    [[nodiscard]] FileStamps stampsOf(const Manifest& of) const {
        FileStamps now;
        if (!manifestFile.empty()) {
            now.add(manifestFile);
        }
        for (const LayerSpec& layer : of.layers) {
            if (layer.source.kind != SourceKind::Memory) {
                now.add(layer.source.path);
            }
        }
        return now;
    }

    // Under refreshMutex: reads the manifest again, processes it and
    // installs the result. The stamps are taken before the files are read,
    // so a change made while processing runs is seen at the next poll.
    bool reprocess(const FileStamps& seen) {
        // Whatever happens next, what was seen counts as handled: a broken
        // file is reported once, and tried again only when it changes again.
        loaded = seen;
        const auto start = Clock::now();
        const auto elapsedMs = [start] {
            return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
        };
        try {
            Manifest next = manifestFile.empty() ? manifest : readManifest(manifestFile);
            loaded = stampsOf(next); // the manifest may name other files now
            const std::shared_ptr<const CellData> current = currentData();
            const std::uint64_t version = current ? current->version + 1 : 1;
            std::shared_ptr<const CellData> cell;
            if (options.process) {
                cell = options.process(manifestFile, version);
            } else {
                std::unique_ptr<CellData> made = processCell(next, cache.get());
                made->version = version;
                cell = std::move(made);
            }
            if (!current || cell->version <= current->version) {
                // A hook that stamped nothing (or too little): the layers are
                // shared, so the copy costs nothing.
                auto stamped = std::make_shared<CellData>(*cell);
                stamped->version = version;
                cell = std::move(stamped);
            }
            manifest = std::move(next);
            const double ms = elapsedMs();
            spdlog::info("cell \"{}\" updated to version {} in {:.0f} ms", cell->name,
                         cell->version, ms);
            install(std::move(cell), ms);
            return true;
        } catch (const std::exception& error) {
            // Error from processing, or whatever a host's hook throws: the
            // watcher's thread must not end with it.
            fail(error.what(), elapsedMs());
            return false;
        }
    }

    [[nodiscard]] std::shared_ptr<const CellData> currentData() const {
        const std::lock_guard lock(dataMutex);
        return data;
    }

    void install(std::shared_ptr<const CellData> next, double ms) {
        std::vector<std::function<void(const std::shared_ptr<const CellData>&)>> notify;
        {
            const std::lock_guard lock(dataMutex);
            const bool first = !data;
            data = next;
            lastError.reset();
            lastProcessMs = ms;
            updates += first ? 0 : 1;
            notify = callbacks;
        }
        for (const auto& callback : notify) {
            callback(next);
        }
    }

    void fail(const std::string& why, double ms) {
        std::vector<std::function<void(const std::string&)>> notify;
        std::uint64_t keeping = 0;
        {
            const std::lock_guard lock(dataMutex);
            lastError = why;
            lastProcessMs = ms;
            ++failures;
            keeping = data ? data->version : 0;
            notify = errorCallbacks;
        }
        spdlog::error("cell update rejected, keeping version {}: {}", keeping, why);
        for (const auto& callback : notify) {
            callback(why);
        }
    }

    // The first version; throws what processing throws.
    void processFirst() {
        const auto start = Clock::now();
        loaded = stampsOf(manifest);
        std::shared_ptr<const CellData> cell;
        if (options.process) {
            cell = options.process(manifestFile, 1);
        } else {
            std::unique_ptr<CellData> made = processCell(manifest, cache.get());
            made->version = 1;
            cell = std::move(made);
        }
        install(std::move(cell),
                std::chrono::duration<double, std::milli>(Clock::now() - start).count());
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
    mState->processFirst();
}

LiveCell::LiveCell(Manifest manifest, LiveCellOptions options)
    : mState(std::make_unique<State>()) {
    mState->options = std::move(options);
    if (!mState->options.cacheDirectory.empty()) {
        mState->cache = std::make_unique<ProcessedCache>(mState->options.cacheDirectory);
    }
    mState->manifest = std::move(manifest);
    mState->processFirst();
}

LiveCell::~LiveCell() {
    mState->watcher.reset();
}

std::shared_ptr<const CellData> LiveCell::current() const {
    return mState->currentData();
}

std::optional<std::string> LiveCell::lastError() const {
    const std::lock_guard lock(mState->dataMutex);
    return mState->lastError;
}

std::uint64_t LiveCell::updates() const {
    const std::lock_guard lock(mState->dataMutex);
    return mState->updates;
}

std::uint64_t LiveCell::failures() const {
    const std::lock_guard lock(mState->dataMutex);
    return mState->failures;
}

double LiveCell::lastProcessMs() const {
    const std::lock_guard lock(mState->dataMutex);
    return mState->lastProcessMs;
}

void LiveCell::onUpdate(std::function<void(const std::shared_ptr<const CellData>&)> callback) {
    const std::lock_guard lock(mState->dataMutex);
    mState->callbacks.push_back(std::move(callback));
}

void LiveCell::onError(std::function<void(const std::string&)> callback) {
    const std::lock_guard lock(mState->dataMutex);
    mState->errorCallbacks.push_back(std::move(callback));
}

bool LiveCell::refresh() {
    const std::lock_guard lock(mState->refreshMutex);
    FileStamps now = mState->stampsOf(mState->manifest);
    if (now == mState->loaded) {
        return false;
    }
    return mState->reprocess(now);
}

void LiveCell::startWatching() {
    const std::lock_guard lock(mState->watchMutex);
    if (mState->watcher || mState->stopped) {
        return;
    }
    State& state = *mState;
    FileStamps handled;
    {
        const std::lock_guard refreshing(state.refreshMutex);
        handled = state.loaded;
    }
    // Each poll stamps what the manifest serving now names; a settled change
    // that refresh() has not handled meanwhile is re-processed.
    mState->watcher = std::make_unique<FileWatcher>(
        state.options.pollInterval,
        [&state] {
            const std::lock_guard refreshing(state.refreshMutex);
            return state.stampsOf(state.manifest);
        },
        [&state](const FileStamps& now) {
            const std::lock_guard refreshing(state.refreshMutex);
            if (now != state.loaded) {
                (void)state.reprocess(now);
            }
            return true;
        },
        std::move(handled));
}

void LiveCell::stopWatching() {
    const std::lock_guard lock(mState->watchMutex);
    mState->stopped = true;
    if (mState->watcher) {
        mState->watcher->requestStop();
    }
}

std::unique_ptr<LiveCell> makeBuiltinLiveCell(const BuiltinCellOptions& cell,
                                              LiveCellOptions options) {
    return std::make_unique<LiveCell>(makeBuiltinCell(cell).manifest, std::move(options));
}

} // namespace marion
