#include "Robust.h"

#include <marion/balancer/CostTable.h>
#include <marion/core/Assert.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <bit>
#include <cmath>

namespace marion::balancer {

using nlohmann::json;

CostStats robustStats(std::vector<double> samplesMs) {
    std::erase_if(samplesMs, [](double v) { return !std::isfinite(v) || v < 0.0; });
    return robustSummary(std::move(samplesMs));
}

CostStats robustSummary(std::vector<double> samplesMs) {
    std::erase_if(samplesMs, [](double v) { return !std::isfinite(v); });
    CostStats stats;
    stats.samples = samplesMs.size();
    if (samplesMs.empty()) {
        return stats;
    }
    std::sort(samplesMs.begin(), samplesMs.end());
    const std::size_t n = samplesMs.size();
    // A quarter off each end, and at least one from three samples on (the
    // median of three), so a single wild sample never decides.
    const std::size_t trim = std::max(n / 4, n >= 3 ? std::size_t{1} : std::size_t{0});
    double sum = 0.0;
    for (std::size_t i = trim; i < n - trim; ++i) {
        sum += samplesMs[i];
    }
    stats.meanMs = sum / static_cast<double>(n - 2 * trim);
    const auto median = [](std::vector<double>& v) {
        const std::size_t m = v.size() / 2;
        return v.size() % 2 == 1 ? v[m] : 0.5 * (v[m - 1] + v[m]);
    };
    std::vector<double> sorted = samplesMs;
    const double centre = median(sorted);
    std::vector<double> deviations;
    deviations.reserve(n);
    for (const double v : samplesMs) {
        deviations.push_back(std::abs(v - centre));
    }
    std::sort(deviations.begin(), deviations.end());
    stats.spreadMs = 1.4826 * median(deviations);
    return stats;
}

std::string checkCostSettings(const std::vector<CostSetting>& settings, std::size_t layerCount) {
    const auto count = static_cast<int>(settings.size());
    for (int i = 0; i < count; ++i) {
        const CostSetting& s = settings[static_cast<std::size_t>(i)];
        const std::string what = "cost setting \"" + s.name + "\"";
        if (s.name.empty()) {
            return "a cost setting has no name";
        }
        for (int j = 0; j < i; ++j) {
            if (settings[static_cast<std::size_t>(j)].name == s.name) {
                return what + " is listed twice";
            }
        }
        if (!std::isfinite(s.baseline) || (s.off && !std::isfinite(*s.off)) ||
            !std::all_of(s.samples.begin(), s.samples.end(),
                         [](double v) { return std::isfinite(v); })) {
            return what + " has a value that is not a finite number";
        }
        if (s.layer < -1 || s.layer >= static_cast<int>(layerCount)) {
            return what + " names layer " + std::to_string(s.layer) + " of " +
                   std::to_string(layerCount);
        }
        if (s.gate != -1) {
            if (s.gate < 0 || s.gate >= count || s.gate == i) {
                return what + " names gate " + std::to_string(s.gate) + ", not another setting";
            }
            const CostSetting& gate = settings[static_cast<std::size_t>(s.gate)];
            if (gate.gate != -1) {
                return what + " is gated by \"" + gate.name + "\", which has a gate itself";
            }
            if (gate.samples.empty()) {
                return what + " is gated by \"" + gate.name + "\", which is never timed on";
            }
        }
    }
    return {};
}

CostTable::CostTable(std::vector<std::string> layers, std::size_t workers, double referencePixels,
                     std::vector<CostSetting> settings)
    : mLayers(std::move(layers))
    , mSettings(std::move(settings))
    , mWorkers(workers)
    , mReferencePixels(referencePixels) {
    MARION_ASSERT(mLayers.size() <= MAX_LAYERS, "CostTable: more than 63 layers");
    MARION_ASSERT(checkCostSettings(mSettings, mLayers.size()).empty(),
                  "CostTable: invalid cost settings");
    MARION_ASSERT(workers >= 1, "CostTable: no workers");
    MARION_ASSERT(referencePixels >= 1.0 && std::isfinite(referencePixels),
                  "CostTable: reference pixels must be at least 1");
    mModel = maskCount() <= FULL_TABLE_LIMIT ? CostModel::Full : CostModel::Additive;
    for (Worker& worker : mWorkers) {
        if (mModel == CostModel::Full) {
            worker.entries.resize(static_cast<std::size_t>(maskCount()));
        }
        worker.layerMs.assign(mLayers.size(), 0.0);
        for (const CostSetting& setting : mSettings) {
            worker.settingMs.emplace_back(setting.samples.size(), 0.0);
            worker.settingExponent.push_back(1.0);
        }
    }
}

std::uint64_t CostTable::maskCount() const noexcept {
    return std::uint64_t{1} << mLayers.size();
}

CostTable CostTable::withSettings(std::vector<CostSetting> settings) const {
    CostTable copy(mLayers, mWorkers.size(), mReferencePixels, std::move(settings));
    for (std::size_t i = 0; i < mWorkers.size(); ++i) {
        Worker& to = copy.mWorkers[i];
        const Worker& from = mWorkers[i];
        to.entries = from.entries;
        to.baseMs = from.baseMs;
        to.layerMs = from.layerMs;
        to.exponent = from.exponent;
        to.lawPixels = from.lawPixels;
        to.lawExponents = from.lawExponents;
        to.drift = from.drift;
    }
    return copy;
}

void CostTable::setEntry(std::size_t worker, std::uint64_t mask, CostStats stats) {
    MARION_ASSERT(worker < mWorkers.size(), "CostTable::setEntry(): no such worker");
    MARION_ASSERT(mModel == CostModel::Full && mask < maskCount(),
                  "CostTable::setEntry(): the table holds no such mask");
    mWorkers[worker].entries[static_cast<std::size_t>(mask)] = stats;
}

void CostTable::setAdditive(std::size_t worker, double baseMs, std::vector<double> layerMs) {
    MARION_ASSERT(worker < mWorkers.size(), "CostTable::setAdditive(): no such worker");
    MARION_ASSERT(layerMs.size() == mLayers.size(), "CostTable::setAdditive(): one cost per layer");
    mWorkers[worker].baseMs = baseMs;
    mWorkers[worker].layerMs = std::move(layerMs);
}

void CostTable::setResolutionExponent(std::size_t worker, double exponent) {
    MARION_ASSERT(worker < mWorkers.size(), "CostTable::setResolutionExponent(): no such worker");
    // Outside [0, 2] a fit is noise, not a frame-time law.
    mWorkers[worker].exponent = std::isfinite(exponent) ? std::clamp(exponent, 0.0, 2.0) : 1.0;
    mWorkers[worker].lawPixels.clear();
    mWorkers[worker].lawExponents.clear();
}

void CostTable::setResolutionLaw(std::size_t worker, std::vector<double> larger,
                                 std::vector<double> exponents) {
    MARION_ASSERT(worker < mWorkers.size(), "CostTable::setResolutionLaw(): no such worker");
    MARION_ASSERT(exponents.size() == larger.size() + 1,
                  "CostTable::setResolutionLaw(): one exponent more than sizes");
    double below = mReferencePixels;
    for (const double pixels : larger) {
        MARION_ASSERT(std::isfinite(pixels) && pixels > below,
                      "CostTable::setResolutionLaw(): sizes must rise from above the reference");
        below = pixels;
    }
    for (double& exponent : exponents) {
        exponent = std::isfinite(exponent) ? std::clamp(exponent, 0.0, 2.0) : 1.0;
    }
    Worker& w = mWorkers[worker];
    w.exponent = exponents.front();
    w.lawPixels = std::move(larger);
    w.lawExponents.assign(exponents.begin() + 1, exponents.end());
}

double CostTable::scaleOf(const Worker& worker, double pixels) const {
    pixels = std::isfinite(pixels) ? std::max(pixels, 1.0) : 1.0;
    double from = mReferencePixels;
    double exponent = worker.exponent;
    double scale = 1.0;
    for (std::size_t i = 0; i < worker.lawPixels.size() && pixels > worker.lawPixels[i]; ++i) {
        scale *= std::pow(worker.lawPixels[i] / from, exponent);
        from = worker.lawPixels[i];
        exponent = worker.lawExponents[i];
    }
    scale *= std::pow(pixels / from, exponent);
    return std::isfinite(scale) ? scale : 0.0;
}

double CostTable::resolutionScale(std::size_t worker, double pixels) const {
    MARION_ASSERT(worker < mWorkers.size(), "CostTable::resolutionScale(): no such worker");
    return scaleOf(mWorkers[worker], pixels);
}

void CostTable::setSettingCosts(std::size_t worker, std::size_t setting,
                                std::vector<double> deltaMs, double exponent) {
    MARION_ASSERT(worker < mWorkers.size() && setting < mSettings.size(),
                  "CostTable::setSettingCosts(): no such worker or setting");
    MARION_ASSERT(deltaMs.size() == mSettings[setting].samples.size(),
                  "CostTable::setSettingCosts(): one cost per sample");
    for (double& ms : deltaMs) {
        ms = std::isfinite(ms) ? ms : 0.0;
    }
    mWorkers[worker].settingMs[setting] = std::move(deltaMs);
    mWorkers[worker].settingExponent[setting] =
        std::isfinite(exponent) ? std::clamp(exponent, 0.0, 2.0) : 1.0;
}

double CostTable::settingExponent(std::size_t worker, std::size_t setting) const {
    MARION_ASSERT(worker < mWorkers.size() && setting < mSettings.size(),
                  "CostTable::settingExponent(): no such worker or setting");
    return mWorkers[worker].settingExponent[setting];
}

const std::vector<double>& CostTable::settingCosts(std::size_t worker, std::size_t setting) const {
    MARION_ASSERT(worker < mWorkers.size() && setting < mSettings.size(),
                  "CostTable::settingCosts(): no such worker or setting");
    return mWorkers[worker].settingMs[setting];
}

double CostTable::settingMs(const Worker& worker, std::size_t setting, double value) const {
    const CostSetting& s = mSettings[setting];
    const std::vector<double>& costs = worker.settingMs[setting];
    if (s.off && value == *s.off) {
        for (std::size_t i = 0; i < s.samples.size(); ++i) {
            if (s.samples[i] == *s.off) {
                return costs[i];
            }
        }
        return 0.0; // off is the baseline
    }
    // The timed points away from `off`, the baseline among them, by value.
    std::vector<std::pair<double, double>> points;
    if (!(s.off && s.baseline == *s.off)) {
        points.emplace_back(s.baseline, 0.0);
    }
    for (std::size_t i = 0; i < s.samples.size(); ++i) {
        if (!(s.off && s.samples[i] == *s.off)) {
            points.emplace_back(s.samples[i], costs[i]);
        }
    }
    if (points.empty()) {
        return 0.0;
    }
    std::sort(points.begin(), points.end());
    if (value <= points.front().first) {
        return points.front().second;
    }
    for (std::size_t i = 1; i < points.size(); ++i) {
        const auto [x1, y1] = points[i];
        if (value <= x1) {
            const auto [x0, y0] = points[i - 1];
            return x1 > x0 ? y0 + (y1 - y0) * (value - x0) / (x1 - x0) : y1;
        }
    }
    return points.back().second;
}

double CostTable::settingsMs(std::size_t worker, const RequestShape& request) const {
    MARION_ASSERT(worker < mWorkers.size(), "CostTable::settingsMs(): no such worker");
    const auto valueOf = [&](std::size_t i) {
        const double v = i < request.settings.size() ? request.settings[i] : mSettings[i].baseline;
        return std::isfinite(v) ? v : mSettings[i].baseline;
    };
    const Worker& w = mWorkers[worker];
    const double pixels = std::isfinite(request.pixels) ? std::max(request.pixels, 1.0) : 1.0;
    double ms = 0.0;
    std::vector<double> byLayer(mLayers.size(), 0.0);
    for (std::size_t i = 0; i < mSettings.size(); ++i) {
        const CostSetting& s = mSettings[i];
        if (s.layer >= 0 && ((request.mask >> s.layer) & 1u) == 0) {
            continue;
        }
        if (s.gate >= 0) {
            const auto gate = static_cast<std::size_t>(s.gate);
            if (valueOf(gate) == mSettings[gate].baseline) {
                continue;
            }
        }
        const double added = settingMs(w, i, valueOf(i)) * layerShare(w, s.layer, request.mask) *
                             std::pow(pixels / mReferencePixels, w.settingExponent[i]);
        (s.layer >= 0 ? byLayer[static_cast<std::size_t>(s.layer)] : ms) += added;
    }
    // A layer's settings together never save more than the layer costs in
    // this mask.
    for (std::size_t l = 0; l < byLayer.size(); ++l) {
        if (byLayer[l] < 0.0) {
            const std::uint64_t bit = std::uint64_t{1} << l;
            const double layerMs =
                std::max(0.0, referenceMs(w, request.mask) - referenceMs(w, request.mask & ~bit)) *
                scaleOf(w, pixels);
            byLayer[l] = std::max(byLayer[l], -layerMs);
        }
        ms += byLayer[l];
    }
    return std::isfinite(ms) ? ms : 0.0;
}

double CostTable::layerShare(const Worker& worker, int layer, std::uint64_t mask) const {
    if (layer < 0) {
        return 1.0;
    }
    const std::uint64_t bit = std::uint64_t{1} << layer;
    const std::uint64_t all = maskCount() - 1;
    const double timed = referenceMs(worker, all) - referenceMs(worker, all & ~bit);
    const double here = referenceMs(worker, mask) - referenceMs(worker, mask & ~bit);
    if (!(timed > 0.0) || !std::isfinite(here)) {
        return 1.0; // the layer's cost is within noise: no basis for a share
    }
    return std::clamp(here / timed, 0.0, 4.0);
}

std::optional<CostStats> CostTable::entry(std::size_t worker, std::uint64_t mask) const {
    MARION_ASSERT(worker < mWorkers.size(), "CostTable::entry(): no such worker");
    if (mask >= maskCount()) {
        return std::nullopt;
    }
    const Worker& w = mWorkers[worker];
    if (mModel == CostModel::Full) {
        return w.entries[static_cast<std::size_t>(mask)];
    }
    return CostStats{referenceMs(w, mask), 0.0, 0};
}

double CostTable::resolutionExponent(std::size_t worker) const {
    MARION_ASSERT(worker < mWorkers.size(), "CostTable::resolutionExponent(): no such worker");
    return mWorkers[worker].exponent;
}

double CostTable::referenceMs(const Worker& worker, std::uint64_t mask) const {
    if (mModel == CostModel::Full) {
        const CostStats& stats = worker.entries[static_cast<std::size_t>(mask & (maskCount() - 1))];
        if (stats.samples > 0) {
            return stats.meanMs;
        }
        // Never timed (every sample failed): the mean of the worker's timed
        // entries, so the request still weighs something in its queue.
        double sum = 0.0;
        std::size_t timed = 0;
        for (const CostStats& other : worker.entries) {
            if (other.samples > 0) {
                sum += other.meanMs;
                ++timed;
            }
        }
        return timed > 0 ? sum / static_cast<double>(timed) : 0.0;
    }
    double ms = worker.baseMs;
    for (std::size_t i = 0; i < mLayers.size(); ++i) {
        if ((mask >> i) & 1u) {
            ms += worker.layerMs[i];
        }
    }
    return std::max(0.0, ms);
}

double CostTable::estimateMs(std::size_t worker, const RequestShape& request) const {
    MARION_ASSERT(worker < mWorkers.size(), "CostTable::estimateMs(): no such worker");
    const Worker& w = mWorkers[worker];
    const double pixels = std::isfinite(request.pixels) ? std::max(request.pixels, 1.0) : 1.0;
    const double scale = scaleOf(w, pixels);
    const double ms =
        w.drift * std::max(0.0, referenceMs(w, request.mask) * scale + settingsMs(worker, request));
    return std::isfinite(ms) ? std::max(ms, 0.0) : 0.0;
}

double CostTable::drift(std::size_t worker) const {
    MARION_ASSERT(worker < mWorkers.size(), "CostTable::drift(): no such worker");
    return mWorkers[worker].drift;
}

void CostTable::refine(std::size_t worker, const RequestShape& request, double measuredMs,
                       double alpha) {
    MARION_ASSERT(worker < mWorkers.size(), "CostTable::refine(): no such worker");
    if (!std::isfinite(measuredMs) || measuredMs < 0.0 || !(alpha > 0.0 && alpha <= 1.0)) {
        return;
    }
    Worker& w = mWorkers[worker];
    const double pixels = std::isfinite(request.pixels) ? std::max(request.pixels, 1.0) : 1.0;
    const double scale = scaleOf(w, pixels);
    // First what every mask shares (the device warmer, another tenant, a
    // table timed under other load): the worker's drift factor, moved by
    // the log of this frame's error, at most e^1 a frame so that one wild
    // frame cannot swing it.
    const double settings = settingsMs(worker, request);
    const double model = std::max(0.0, referenceMs(w, request.mask) * scale + settings);
    if (model > 0.0 && measuredMs > 0.0) {
        const double error = std::log(measuredMs / (w.drift * model));
        if (std::isfinite(error)) {
            w.drift = std::clamp(w.drift * std::exp(alpha * std::clamp(error, -1.0, 1.0)),
                                 MIN_DRIFT, MAX_DRIFT);
        }
    }
    // Then the mask's own error, a quarter as fast, so the drift takes what
    // every mask shares and an entry keeps what is its own.
    alpha *= 0.25;
    const double atReference = (measuredMs / w.drift - settings) / std::max(scale, 1e-12);
    if (!std::isfinite(atReference)) {
        return;
    }
    if (mModel == CostModel::Full) {
        CostStats& stats = w.entries[static_cast<std::size_t>(request.mask & (maskCount() - 1))];
        // A setting timed dearer than this frame took can take it below 0;
        // no entry is negative.
        stats.meanMs =
            std::max(0.0, stats.samples == 0 ? atReference
                                             : (1.0 - alpha) * stats.meanMs + alpha * atReference);
        ++stats.samples;
        return;
    }
    // Additive: the error is shared out over the base and the visible layers.
    const double error = atReference - referenceMs(w, request.mask);
    const auto visible = static_cast<double>(std::popcount(request.mask) + 1);
    w.baseMs += alpha * error / visible;
    for (std::size_t i = 0; i < mLayers.size(); ++i) {
        if ((request.mask >> i) & 1u) {
            w.layerMs[i] += alpha * error / visible;
        }
    }
}

std::string CostTable::toJson() const {
    json workers = json::array();
    for (const Worker& w : mWorkers) {
        json entries = json::array();
        const std::uint64_t count = mModel == CostModel::Full ? maskCount() : 0;
        for (std::uint64_t mask = 0; mask < count; ++mask) {
            const CostStats& stats = w.entries[static_cast<std::size_t>(mask)];
            json visible = json::array();
            for (std::size_t i = 0; i < mLayers.size(); ++i) {
                if ((mask >> i) & 1u) {
                    visible.push_back(mLayers[i]);
                }
            }
            entries.push_back({{"mask", mask},
                               {"visible", std::move(visible)},
                               {"mean_ms", stats.meanMs},
                               {"spread_ms", stats.spreadMs},
                               {"samples", stats.samples}});
        }
        workers.push_back(
            {{"resolution_exponent", w.exponent},
             {"resolution_law", {{"pixels", w.lawPixels}, {"exponents", w.lawExponents}}},
             {"base_ms", w.baseMs},
             {"layer_ms", w.layerMs},
             {"setting_ms", w.settingMs},
             {"setting_exponent", w.settingExponent},
             {"drift", w.drift},
             {"entries", std::move(entries)}});
    }
    std::vector<std::string> settingNames;
    for (const CostSetting& s : mSettings) {
        settingNames.push_back(s.name);
    }
    const auto name = [](int index, const std::vector<std::string>& list) {
        return index < 0 ? json(nullptr) : json(list[static_cast<std::size_t>(index)]);
    };
    json settings = json::array();
    for (const CostSetting& s : mSettings) {
        settings.push_back({{"name", s.name},
                            {"baseline", s.baseline},
                            {"samples", s.samples},
                            {"off", s.off ? json(*s.off) : json(nullptr)},
                            {"layer", name(s.layer, mLayers)},
                            {"gate", name(s.gate, settingNames)}});
    }
    return json{{"model", mModel == CostModel::Full ? "full" : "additive"},
                {"reference_pixels", mReferencePixels},
                {"layers", mLayers},
                {"settings", std::move(settings)},
                {"workers", std::move(workers)}}
        .dump();
}

std::optional<CostTable> CostTable::fromJson(const std::string& text) {
    try {
        const json j = json::parse(text);
        const auto layers = j.at("layers").get<std::vector<std::string>>();
        const auto& workers = j.at("workers");
        const double reference = j.at("reference_pixels").get<double>();
        if (layers.size() > MAX_LAYERS || !workers.is_array() || workers.empty() ||
            !(reference >= 1.0)) {
            return std::nullopt;
        }
        // Settings name their layer and gate; older tables have none.
        std::vector<CostSetting> settings;
        if (j.contains("settings")) {
            const json& list = j.at("settings");
            std::vector<std::string> names;
            for (const json& s : list) {
                names.push_back(s.at("name").get<std::string>());
            }
            const auto indexOf = [](const json& value, const std::vector<std::string>& among) {
                if (value.is_null()) {
                    return -1;
                }
                const auto it = std::find(among.begin(), among.end(), value.get<std::string>());
                return it == among.end() ? -2 : static_cast<int>(it - among.begin());
            };
            for (const json& s : list) {
                CostSetting setting;
                setting.name = s.at("name").get<std::string>();
                setting.baseline = s.at("baseline").get<double>();
                setting.samples = s.at("samples").get<std::vector<double>>();
                if (!s.at("off").is_null()) {
                    setting.off = s.at("off").get<double>();
                }
                setting.layer = indexOf(s.at("layer"), layers);
                setting.gate = indexOf(s.at("gate"), names);
                settings.push_back(std::move(setting));
            }
            if (!checkCostSettings(settings, layers.size()).empty()) {
                return std::nullopt;
            }
        }
        CostTable table(layers, workers.size(), reference, settings);
        if ((table.mModel == CostModel::Full ? "full" : "additive") != j.at("model")) {
            return std::nullopt;
        }
        for (std::size_t i = 0; i < workers.size(); ++i) {
            const json& w = workers[i];
            table.setResolutionExponent(i, w.at("resolution_exponent").get<double>());
            if (w.contains("resolution_law")) {
                auto larger = w.at("resolution_law").at("pixels").get<std::vector<double>>();
                auto exponents = w.at("resolution_law").at("exponents").get<std::vector<double>>();
                double below = reference;
                for (const double pixels : larger) {
                    if (!(std::isfinite(pixels) && pixels > below)) {
                        return std::nullopt;
                    }
                    below = pixels;
                }
                if (exponents.size() != larger.size()) {
                    return std::nullopt;
                }
                exponents.insert(exponents.begin(), table.resolutionExponent(i));
                table.setResolutionLaw(i, std::move(larger), std::move(exponents));
            }
            auto layerMs = w.at("layer_ms").get<std::vector<double>>();
            if (layerMs.size() != layers.size()) {
                return std::nullopt;
            }
            table.setAdditive(i, w.at("base_ms").get<double>(), std::move(layerMs));
            const double drift = w.value("drift", 1.0);
            table.mWorkers[i].drift =
                std::isfinite(drift) ? std::clamp(drift, MIN_DRIFT, MAX_DRIFT) : 1.0;
            if (!settings.empty()) {
                auto settingMs = w.at("setting_ms").get<std::vector<std::vector<double>>>();
                if (settingMs.size() != settings.size()) {
                    return std::nullopt;
                }
                for (std::size_t s = 0; s < settings.size(); ++s) {
                    if (settingMs[s].size() != settings[s].samples.size()) {
                        return std::nullopt;
                    }
                    table.setSettingCosts(i, s, std::move(settingMs[s]),
                                          w.at("setting_exponent").at(s).get<double>());
                }
            }
            if (table.mModel == CostModel::Full) {
                const json& entries = w.at("entries");
                if (entries.size() != table.maskCount()) {
                    return std::nullopt;
                }
                for (const json& e : entries) {
                    const auto mask = e.at("mask").get<std::uint64_t>();
                    if (mask >= table.maskCount()) {
                        return std::nullopt;
                    }
                    table.setEntry(i, mask,
                                   {e.at("mean_ms").get<double>(), e.at("spread_ms").get<double>(),
                                    e.at("samples").get<std::size_t>()});
                }
            }
        }
        return table;
    } catch (const json::exception&) {
        return std::nullopt;
    }
}

} // namespace marion::balancer
