#pragma once
// A processed cell that follows its data (paper §3.2: illustrations follow
// the data automatically). The manifest and every input file are watched; a
// change is re-processed in the background (unchanged layers come from the
// cache) and the new CellData is swapped in whole, so a frame that took a
// snapshot never mixes old and new data. An invalid new file keeps the old
// data and reports why.

#include <marion/core/Export.h>
#include <marion/data/BuiltinCell.h>
#include <marion/data/CellData.h>
#include <marion/data/Manifest.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>

namespace marion {

struct LiveCellOptions {
    // Processed-data cache folder; empty disables the cache.
    std::filesystem::path cacheDirectory;
    // How often the watcher looks at the files' sizes and modification times.
    std::chrono::milliseconds pollInterval{500};
};

class MARION_EXPORT LiveCell {
public:
    // Loads and processes `manifestFile` now; throws IoError, DataFileError or
    // LayerProcessingError when the first version cannot be built.
    LiveCell(std::filesystem::path manifestFile, LiveCellOptions options = {});
    // Processes a manifest made in code (the built-in cell); nothing to watch.
    LiveCell(Manifest manifest, LiveCellOptions options = {});
    // Stops the watcher and waits for it.
    ~LiveCell();
    LiveCell(const LiveCell&) = delete;
    LiveCell& operator=(const LiveCell&) = delete;
    LiveCell(LiveCell&&) = delete;
    LiveCell& operator=(LiveCell&&) = delete;

    // The current data, whole; hold it for the length of a frame.
    [[nodiscard]] std::shared_ptr<const CellData> current() const;
    // Starts polling the files in a background thread (idempotent).
    void startWatching();
    // Looks at the files now; when any changed, re-processes and swaps in the
    // new version. Returns whether a new version was installed. Never throws
    // for bad data: the failure is kept in lastError() and logged.
    bool refresh();
    // Why the last re-processing failed, or nullopt after a success.
    [[nodiscard]] std::optional<std::string> lastError() const;
    // Called (on the thread that installed it) with every new version.
    void onUpdate(std::function<void(const std::shared_ptr<const CellData>&)> callback);

private:
    struct State;
    std::unique_ptr<State> mState;
};

// The built-in cell's manifest, processed; for hosts that start without one.
[[nodiscard]] MARION_EXPORT std::unique_ptr<LiveCell>
makeBuiltinLiveCell(const BuiltinCellOptions& cell, LiveCellOptions options = {});

} // namespace marion
