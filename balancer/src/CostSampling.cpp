#include "Require.h"

#include <marion/balancer/CostSampling.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <thread>

namespace marion::balancer {

namespace {

// What each setting adds at each of its samples: the all-visible mask timed
// with the setting there, less the same mask with it at its baseline (with
// its gate on, for a gated setting: the gate's first sample). Gates come
// first so their timings serve as the baselines of what they gate.
std::vector<std::vector<double>>
timeSettings(const std::vector<CostSetting>& settings, const CostStats& all,
             const std::function<CostStats(const std::vector<SettingValue>&)>& timeWith) {
    std::vector<std::vector<CostStats>> stats(settings.size());
    const auto timeOne = [&](std::size_t i) {
        const CostSetting& s = settings[i];
        std::vector<SettingValue> context;
        if (s.gate >= 0) {
            const CostSetting& gate = settings[static_cast<std::size_t>(s.gate)];
            context.push_back({gate.name, gate.samples.front()});
        }
        for (const double value : s.samples) {
            std::vector<SettingValue> values = context;
            values.push_back({s.name, value});
            stats[i].push_back(timeWith(values));
        }
    };
    for (std::size_t i = 0; i < settings.size(); ++i) {
        if (settings[i].gate < 0) {
            timeOne(i);
        }
    }
    for (std::size_t i = 0; i < settings.size(); ++i) {
        if (settings[i].gate >= 0) {
            timeOne(i);
        }
    }
    std::vector<std::vector<double>> deltas(settings.size());
    for (std::size_t i = 0; i < settings.size(); ++i) {
        const int gate = settings[i].gate;
        const CostStats& base = gate < 0 ? all : stats[static_cast<std::size_t>(gate)].front();
        for (const CostStats& timed : stats[i]) {
            // A failed timing adds nothing rather than a guess.
            deltas[i].push_back(timed.samples > 0 && base.samples > 0 ? timed.meanMs - base.meanMs
                                                                      : 0.0);
        }
    }
    return deltas;
}

} // namespace

std::vector<std::uint64_t> sampledMasks(std::size_t layerCount) {
    require(layerCount <= CostTable::MAX_LAYERS, "sampledMasks(): more than 63 layers");
    const std::uint64_t count = std::uint64_t{1} << layerCount;
    std::vector<std::uint64_t> masks;
    if (count <= CostTable::FULL_TABLE_LIMIT) {
        for (std::uint64_t mask = 0; mask < count; ++mask) {
            masks.push_back(mask);
        }
        return masks;
    }
    masks.push_back(0);
    for (std::size_t i = 0; i < layerCount; ++i) {
        masks.push_back(std::uint64_t{1} << i);
    }
    masks.push_back(count - 1);
    return masks;
}

CostTable sampleCosts(const SamplingPlan& plan, const Sampler& sampler, SamplingReport* report) {
    require(plan.workers >= 1 && plan.viewpoints >= 1 && plan.repetitions >= 1,
            "sampleCosts(): a plan needs workers, viewpoints and repetitions");
    require(plan.width >= 1 && plan.height >= 1 && plan.secondWidth >= 1 && plan.secondHeight >= 1,
            "sampleCosts(): sizes must be positive");
    const auto start = std::chrono::steady_clock::now();
    const double referencePixels = static_cast<double>(plan.width) * plan.height;
    require(checkCostSettings(plan.settings, plan.layers.size()).empty(),
            "sampleCosts(): invalid cost settings (checkCostSettings() says why)");
    CostTable table(plan.layers, plan.workers, referencePixels, plan.settings);
    const std::vector<std::uint64_t> masks = sampledMasks(plan.layers.size());
    const std::uint64_t all = table.maskCount() - 1;
    std::atomic<std::size_t> renders{0};
    std::atomic<std::size_t> failed{0};
    std::atomic<std::size_t> settingRenders{0};

    const auto timeAll = [&](std::size_t worker, std::uint64_t mask, int width, int height,
                             const std::vector<SettingValue>& settings = {}) {
        std::vector<double> samples;
        for (int view = 0; view < plan.viewpoints; ++view) {
            for (int repeat = 0; repeat < plan.repetitions; ++repeat) {
                const double ms = sampler({worker, mask, view, width, height, settings});
                ++renders;
                if (std::isfinite(ms) && ms >= 0.0) {
                    samples.push_back(ms);
                } else {
                    ++failed;
                }
            }
        }
        return robustStats(std::move(samples));
    };

    // Each worker fills only its own row of the table.
    std::vector<std::thread> threads;
    std::vector<std::vector<CostStats>> results(plan.workers);
    std::vector<double> exponents(plan.workers, 1.0);
    std::vector<std::vector<std::vector<double>>> settingMs(plan.workers);
    std::vector<double> settingSeconds(plan.workers, 0.0);
    for (std::size_t worker = 0; worker < plan.workers; ++worker) {
        threads.emplace_back([&, worker] {
            for (const std::uint64_t mask : masks) {
                results[worker].push_back(timeAll(worker, mask, plan.width, plan.height));
            }
            const CostStats small = results[worker].back().samples > 0 && masks.back() == all
                                        ? results[worker].back()
                                        : timeAll(worker, all, plan.width, plan.height);
            const CostStats large = timeAll(worker, all, plan.secondWidth, plan.secondHeight);
            const double secondPixels = static_cast<double>(plan.secondWidth) * plan.secondHeight;
            if (small.meanMs > 0.0 && large.meanMs > 0.0 && secondPixels != referencePixels) {
                exponents[worker] = std::log(large.meanMs / small.meanMs) /
                                    std::log(secondPixels / referencePixels);
            }
            const auto settingsStart = std::chrono::steady_clock::now();
            settingMs[worker] =
                timeSettings(plan.settings, small, [&](const std::vector<SettingValue>& values) {
                    settingRenders += static_cast<std::size_t>(plan.viewpoints * plan.repetitions);
                    return timeAll(worker, all, plan.width, plan.height, values);
                });
            settingSeconds[worker] =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - settingsStart)
                    .count();
        });
    }
    for (std::thread& thread : threads) {
        thread.join();
    }
    for (std::size_t worker = 0; worker < plan.workers; ++worker) {
        table.setResolutionExponent(worker, exponents[worker]);
        for (std::size_t s = 0; s < plan.settings.size(); ++s) {
            table.setSettingCosts(worker, s, std::move(settingMs[worker][s]));
        }
        if (table.model() == CostModel::Full) {
            for (std::size_t i = 0; i < masks.size(); ++i) {
                table.setEntry(worker, masks[i], results[worker][i]);
            }
        } else {
            // masks = {0, each single layer, all}: base and one cost per layer.
            const double base = results[worker][0].meanMs;
            std::vector<double> layerMs;
            for (std::size_t i = 0; i < plan.layers.size(); ++i) {
                layerMs.push_back(std::max(0.0, results[worker][i + 1].meanMs - base));
            }
            table.setAdditive(worker, base, std::move(layerMs));
        }
    }
    if (report != nullptr) {
        report->seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        report->renders = renders.load();
        report->settingRenders = settingRenders.load();
        report->settingSeconds = *std::max_element(settingSeconds.begin(), settingSeconds.end());
        report->failed = failed.load();
        report->model = table.model();
    }
    return table;
}

} // namespace marion::balancer
