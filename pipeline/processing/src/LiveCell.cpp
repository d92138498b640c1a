#include <marion/processing/CellProcessing.h>
#include <marion/processing/LiveCell.h>

#include <spdlog/spdlog.h>

#include <condition_variable>
#include <map>
#include <mutex>
#include <stop_token>
#include <thread>
#include <vector>

namespace marion {
namespace {

// What the watcher compares: size and modification time of every watched
// path, and of every file below a watched folder (slice folders, multiscale
// stores).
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
        for (auto it = std::filesystem::recursive_directory_iterator(path, ec);
             !ec && it != std::filesystem::recursive_directory_iterator(); it.increment(ec)) {
            if (it->is_regular_file(ec)) {
                stamps[it->path()] = {it->file_size(ec), it->last_write_time(ec)};
            }
        }
        stamps[path] = {0, std::filesystem::last_write_time(path, ec)};
        return;
    }
    stamps[path] = {std::filesystem::file_size(path, ec),
                    std::filesystem::last_write_time(path, ec)};
}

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
    Stamps loaded; // of the version serving, or of the last attempt that failed

    std::mutex watchMutex;
    std::condition_variable_any wake;
    bool stopped = false; // stopWatching() was called: startWatching() starts nothing
    std::jthread watcher; // last: joined before the rest goes

    [[nodiscard]] Stamps stampsOf(const Manifest& of) const {
        Stamps now;
        if (!manifestFile.empty()) {
            stamp(manifestFile, now);
        }
        for (const LayerSpec& layer : of.layers) {
            if (layer.source.kind != SourceKind::Memory) {
                stamp(layer.source.path, now);
            }
        }
        return now;
    }

    // Under refreshMutex: reads the manifest again, processes it and
    // installs the result. The stamps are taken before the files are read,
    // so a change made while processing runs is seen at the next poll.
    bool reprocess(const Stamps& seen) {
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

    // Polls every pollInterval; a change is re-processed once two polls in
    // a row saw the same stamps (it has settled for a whole interval).
    void watch(const std::stop_token& stop) {
        Stamps previous;
        {
            const std::lock_guard lock(refreshMutex);
            previous = stampsOf(manifest);
        }
        std::unique_lock lock(watchMutex);
        while (true) {
            // Woken early only by a stop request.
            (void)wake.wait_for(lock, stop, options.pollInterval, [] { return false; });
            if (stop.stop_requested()) {
                break;
            }
            lock.unlock();
            {
                const std::lock_guard refreshing(refreshMutex);
                Stamps now = stampsOf(manifest);
                if (now == previous && now != loaded && !stop.stop_requested()) {
                    (void)reprocess(now);
                }
                previous = std::move(now);
            }
            lock.lock();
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
    if (mState->watcher.joinable()) {
        mState->watcher.request_stop();
        mState->watcher.join();
    }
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
    Stamps now = mState->stampsOf(mState->manifest);
    if (now == mState->loaded) {
        return false;
    }
    return mState->reprocess(now);
}

void LiveCell::startWatching() {
    const std::lock_guard lock(mState->watchMutex);
    if (mState->watcher.joinable() || mState->stopped) {
        return;
    }
    mState->watcher =
        std::jthread([state = mState.get()](const std::stop_token& stop) { state->watch(stop); });
}

void LiveCell::stopWatching() {
    const std::lock_guard lock(mState->watchMutex);
    mState->stopped = true;
    mState->watcher.request_stop();
}

std::unique_ptr<LiveCell> makeBuiltinLiveCell(const BuiltinCellOptions& cell,
                                              LiveCellOptions options) {
    return std::make_unique<LiveCell>(makeBuiltinCell(cell).manifest, std::move(options));
}

} // namespace marion
