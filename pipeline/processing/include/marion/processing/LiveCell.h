#pragma once
// A processed cell that follows its data (paper §3.2: illustrations follow
// the data automatically). The manifest and every input file are watched; a
// change that has settled is re-processed in the background (unchanged
// layers come from the cache) and the new CellData is swapped in whole, so a
// frame that took a snapshot never mixes old and new data. An invalid new
// file keeps the old data and reports why.

#include <marion/core/Export.h>
#include <marion/data/BuiltinCell.h>
#include <marion/data/CellData.h>
#include <marion/data/Manifest.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>

namespace marion {

struct LiveCellOptions {
    // Processed-data cache folder; empty disables the cache.
    std::filesystem::path cacheDirectory;
    // How often the watcher looks at the files' sizes and modification
    // times. A change is re-processed once two polls in a row saw the same
    // stamps, so a file still being written is not read half-way.
    std::chrono::milliseconds pollInterval{500};
    // Makes a version of the cell from the manifest file (empty: the
    // manifest made in code); throws what processCell throws. Called with
    // one (re-)processing at a time, off the caller's thread once watching.
    // `version` is the one above the current; a host that makes versions
    // elsewhere too (an operator's reload) may stamp a higher one of its own
    // (a lower one is replaced by `version`). Default: readManifest, then
    // processCell through the cache. A host that loads through its own data
    // scene gives that.
    std::function<std::shared_ptr<const CellData>(const std::filesystem::path& manifest,
                                                  std::uint64_t version)>
        process;
};

class MARION_EXPORT LiveCell {
public:
    // Loads and processes `manifestFile` now; throws IoError, DataFileError or
    // LayerProcessingError when the first version cannot be built.
    LiveCell(std::filesystem::path manifestFile, LiveCellOptions options = {});
    // Processes a manifest made in code (the built-in cell); nothing to watch.
    LiveCell(Manifest manifest, LiveCellOptions options = {});
    // Stops the watcher and waits for it (and for a re-processing under way).
    ~LiveCell();
    LiveCell(const LiveCell&) = delete;
    LiveCell& operator=(const LiveCell&) = delete;
    LiveCell(LiveCell&&) = delete;
    LiveCell& operator=(LiveCell&&) = delete;

    // The current data, whole; hold it for the length of a frame.
    [[nodiscard]] std::shared_ptr<const CellData> current() const;
    // Starts polling the files in a background thread (idempotent; nothing
    // after stopWatching()).
    void startWatching();
    // Asks the watcher to stop once what it is doing is done, without
    // waiting for it (the destructor waits). Any thread.
    void stopWatching();
    // Looks at the files now; when any changed, re-processes and swaps in the
    // new version. Returns whether a new version was installed. Never throws
    // for bad data: the failure is kept in lastError() and logged.
    bool refresh();
    // Why the last re-processing failed, or nullopt after a success.
    [[nodiscard]] std::optional<std::string> lastError() const;
    // Called (on the thread that installed it) with every new version.
    void onUpdate(std::function<void(const std::shared_ptr<const CellData>&)> callback);
    // Called (on the thread that tried) with why a new version was refused.
    void onError(std::function<void(const std::string&)> callback);
    // Versions installed after the first, and refused attempts.
    [[nodiscard]] std::uint64_t updates() const;
    [[nodiscard]] std::uint64_t failures() const;
    // How long the last (re-)processing took, successful or not.
    [[nodiscard]] double lastProcessMs() const;

private:
    struct State;
    std::unique_ptr<State> mState;
};

// The built-in cell's manifest, processed; for hosts that start without one.
[[nodiscard]] MARION_EXPORT std::unique_ptr<LiveCell>
makeBuiltinLiveCell(const BuiltinCellOptions& cell, LiveCellOptions options = {});

} // namespace marion
