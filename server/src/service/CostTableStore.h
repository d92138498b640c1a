#pragma once
// Where the cost table persists between runs (under --cost-cache-dir): one
// file per identity of what it measured, so a restart reads it back and
// any change (devices, the dataset's layers, the scene version, the
// settings and the sampling plan) samples anew.

#include <marion/balancer/CostSampling.h>
#include <marion/balancer/CostTable.h>
#include <marion/data/CellData.h>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace marion::server {

class CostTableStore {
public:
    // `folder` empty: nothing persists. `devices`: each worker's renderer.
    CostTableStore(const std::filesystem::path& folder, const CellData& cell,
                   const std::string& sceneVersion, const balancer::SamplingPlan& plan,
                   const std::vector<std::string>& devices);

    // The table saved for this identity when it fits the plan's workers,
    // `layers` and settings (all of them, or none when only the masks were
    // timed before the server stopped); nullopt when there is none, or it
    // does not fit or cannot be read (said in the log: it is sampled again).
    [[nodiscard]] std::optional<balancer::CostTable>
    read(const std::vector<std::string>& layers) const;
    // Saves `table` atomically; a failure is logged, not thrown (the server
    // serves on and samples again at its next start).
    void save(const balancer::CostTable& table) const;

    // The file of this identity; empty when nothing persists.
    [[nodiscard]] const std::filesystem::path& file() const noexcept { return mFile; }

private:
    std::filesystem::path mFile;
    std::size_t mWorkers = 0;
    std::size_t mSettings = 0;
};

} // namespace marion::server
