#include "CostTableStore.h"

#include <marion/core/ContentHash.h>
#include <marion/core/FileIo.h>

#include <spdlog/spdlog.h>

#include <cstdio>

namespace marion::server {
namespace {

// Bumped when what the table measures changes (sampling, renderer).
constexpr const char* COST_TABLE_VERSION = "marion-costs/2";

} // namespace

CostTableStore::CostTableStore(const std::filesystem::path& folder, const CellData& cell,
                               const std::string& sceneVersion, const balancer::SamplingPlan& plan,
                               const std::vector<std::string>& devices)
    : mWorkers(plan.workers)
    , mSettings(plan.settings.size()) {
    if (folder.empty()) {
        return;
    }
    // Per dataset version (the layers' content keys), scene version, what
    // it measures and on which devices.
    std::string identity =
        std::string(COST_TABLE_VERSION) + "|" + cell.name + "|scene:" + sceneVersion;
    for (const CellLayer& layer : cell.layers) {
        identity += "|" + layer.name + ":" + layer.key;
    }
    for (const balancer::CostSetting& setting : plan.settings) {
        identity += "|" + setting.name;
    }
    for (const std::string& device : devices) {
        identity += "|" + device;
    }
    identity += "|" + std::to_string(plan.viewpoints) + "x" + std::to_string(plan.repetitions) +
                "|" + std::to_string(plan.width) + "x" + std::to_string(plan.height);
    char name[32];
    std::snprintf(name, sizeof name, "%016llx.json",
                  static_cast<unsigned long long>(checksum64(
                      {reinterpret_cast<const std::uint8_t*>(identity.data()), identity.size()})));
    mFile = folder / name;
}

std::optional<balancer::CostTable>
CostTableStore::read(const std::vector<std::string>& layers) const {
    std::error_code error;
    if (mFile.empty() || !std::filesystem::exists(mFile, error)) {
        return std::nullopt;
    }
    try {
        std::optional<balancer::CostTable> table =
            balancer::CostTable::fromJson(readFileText(mFile));
        // All the settings, or none: the masks alone are saved as soon as
        // they are timed, so a restart before the settings are keeps them.
        if (table && table->workerCount() == mWorkers && table->layers() == layers &&
            (table->settings().size() == mSettings || table->settings().empty())) {
            spdlog::info(
                "cost table read from {}{}", mFile.string(),
                table->settings().size() == mSettings ? "" : " (masks only: timing the settings)");
            return table;
        }
        spdlog::warn("cost table {} does not fit this server; sampling again", mFile.string());
    } catch (const std::exception& unreadable) {
        spdlog::warn("cost table {} unreadable ({}); sampling again", mFile.string(),
                     unreadable.what());
    }
    return std::nullopt;
}

void CostTableStore::save(const balancer::CostTable& table) const {
    if (mFile.empty()) {
        return;
    }
    try {
        const std::string text = table.toJson();
        std::filesystem::create_directories(mFile.parent_path());
        writeFileAtomically(mFile,
                            {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
    } catch (const std::exception& error) {
        spdlog::warn("cost table not saved: {}", error.what());
    }
}

} // namespace marion::server
