#include "Robust.h"

#include <marion/balancer/CostSampling.h>
#include <marion/core/Assert.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <thread>

namespace marion::balancer {

namespace {

// One render of the all-visible mask at a viewpoint and size with `values`
// set; its ms, or a negative number when it failed.
using SettingRender =
    std::function<double(int viewpoint, int width, int height, const std::vector<SettingValue>&)>;

struct SettingCosts {
    std::vector<double> referenceMs; // by sample, at the reference size
    double exponent = 1.0;
};

// The mean of paired differences, 0 when it is within their noise (less than
// twice its standard error): a cheap effect must not add noise to every
// estimate.
double significantMean(std::vector<double> differences) {
    const CostStats stats = robustSummary(std::move(differences));
    if (stats.samples == 0) {
        return 0.0;
    }
    const double standardError = stats.spreadMs / std::sqrt(static_cast<double>(stats.samples));
    return stats.samples >= 3 && std::abs(stats.meanMs) < 2.0 * standardError ? 0.0 : stats.meanMs;
}

// What each setting adds at each of its samples, at both sizes of the plan:
// every viewpoint and repetition renders the baseline (with the gate on, for
// a gated setting) and each sample next to it, in alternating order, so
// drift between renders (clocks, other tenants) cancels in the paired
// differences. The setting's own
// resolution exponent comes from its largest difference at the two sizes
// (an effect's cost grows with pixels unlike a mask's fixed costs); when the
// two differ in sign or one is within noise, it is taken as 1.
SettingCosts timeSetting(const SamplingPlan& plan, const CostSetting& setting,
                         const SettingRender& render) {
    std::vector<SettingValue> context;
    if (setting.gate >= 0) {
        const CostSetting& gate = plan.settings[static_cast<std::size_t>(setting.gate)];
        context.push_back({gate.name, gate.samples.front()});
    }
    const std::array<std::array<int, 2>, 2> sizes{
        {{plan.width, plan.height}, {plan.secondWidth, plan.secondHeight}}};
    std::array<std::vector<double>, 2> deltas;
    for (std::size_t size = 0; size < sizes.size(); ++size) {
        const int width = sizes[size][0];
        const int height = sizes[size][1];
        std::vector<std::vector<double>> differences(setting.samples.size());
        int round = 0;
        for (int view = 0; view < plan.viewpoints; ++view) {
            for (int repeat = 0; repeat < plan.repetitions; ++repeat, ++round) {
                // Every other round in reverse order, so that a steady drift
                // adds as much to the differences as it takes off.
                const bool reverse = round % 2 == 1;
                const auto renderSample = [&](std::size_t k) {
                    std::vector<SettingValue> values = context;
                    values.push_back({setting.name, setting.samples[k]});
                    return render(view, width, height, values);
                };
                std::vector<double> ms(setting.samples.size());
                if (reverse) {
                    for (std::size_t k = ms.size(); k-- > 0;) {
                        ms[k] = renderSample(k);
                    }
                }
                const double base = render(view, width, height, context);
                if (!reverse) {
                    for (std::size_t k = 0; k < ms.size(); ++k) {
                        ms[k] = renderSample(k);
                    }
                }
                for (std::size_t k = 0; k < ms.size(); ++k) {
                    if (std::isfinite(base) && base >= 0.0 && std::isfinite(ms[k]) &&
                        ms[k] >= 0.0) {
                        differences[k].push_back(ms[k] - base);
                    }
                }
            }
        }
        for (std::vector<double>& d : differences) {
            deltas[size].push_back(significantMean(std::move(d)));
        }
    }
    const double small = static_cast<double>(plan.width) * plan.height;
    const double large = static_cast<double>(plan.secondWidth) * plan.secondHeight;
    SettingCosts costs;
    std::size_t largest = 0;
    for (std::size_t k = 0; k < setting.samples.size(); ++k) {
        if (std::abs(deltas[1][k]) > std::abs(deltas[1][largest])) {
            largest = k;
        }
    }
    if (!setting.samples.empty() && large != small &&
        deltas[0][largest] * deltas[1][largest] > 0.0) {
        const double fitted =
            std::log(deltas[1][largest] / deltas[0][largest]) / std::log(large / small);
        costs.exponent = std::isfinite(fitted) ? std::clamp(fitted, 0.0, 2.0) : 1.0;
    }
    for (const double delta : deltas[1]) {
        costs.referenceMs.push_back(delta * std::pow(small / large, costs.exponent));
    }
    return costs;
}

} // namespace

std::vector<std::uint64_t> sampledMasks(std::size_t layerCount) {
    MARION_ASSERT(layerCount <= CostTable::MAX_LAYERS, "sampledMasks(): more than 63 layers");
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
    MARION_ASSERT(plan.workers >= 1 && plan.viewpoints >= 1 && plan.repetitions >= 1,
                  "sampleCosts(): a plan needs workers, viewpoints and repetitions");
    MARION_ASSERT(plan.width >= 1 && plan.height >= 1 && plan.secondWidth >= 1 &&
                      plan.secondHeight >= 1,
                  "sampleCosts(): sizes must be positive");
    const auto start = std::chrono::steady_clock::now();
    const double referencePixels = static_cast<double>(plan.width) * plan.height;
    MARION_ASSERT(checkCostSettings(plan.settings, plan.layers.size()).empty(),
                  "sampleCosts(): invalid cost settings (checkCostSettings() says why)");
    CostTable table(plan.layers, plan.workers, referencePixels, plan.settings);
    const std::vector<std::uint64_t> masks = sampledMasks(plan.layers.size());
    const std::uint64_t all = table.maskCount() - 1;
    std::atomic<std::size_t> renders{0};
    std::atomic<std::size_t> failed{0};

    const auto timeAll = [&](std::size_t worker, std::uint64_t mask, int width, int height) {
        std::vector<double> samples;
        for (int view = 0; view < plan.viewpoints; ++view) {
            for (int repeat = 0; repeat < plan.repetitions; ++repeat) {
                const double ms = sampler({worker, mask, view, width, height, {}});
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
    std::vector<double> thirdExponents(plan.workers, 1.0);
    const double secondPixels = static_cast<double>(plan.secondWidth) * plan.secondHeight;
    const double thirdPixels = static_cast<double>(plan.thirdWidth) * plan.thirdHeight;
    const bool third = plan.thirdWidth > 0 && plan.thirdHeight > 0 &&
                       secondPixels > referencePixels && thirdPixels > secondPixels;
    for (std::size_t worker = 0; worker < plan.workers; ++worker) {
        threads.emplace_back([&, worker] {
            for (const std::uint64_t mask : masks) {
                results[worker].push_back(timeAll(worker, mask, plan.width, plan.height));
            }
            const CostStats small = results[worker].back().samples > 0 && masks.back() == all
                                        ? results[worker].back()
                                        : timeAll(worker, all, plan.width, plan.height);
            const CostStats large = timeAll(worker, all, plan.secondWidth, plan.secondHeight);
            if (small.meanMs > 0.0 && large.meanMs > 0.0 && secondPixels != referencePixels) {
                exponents[worker] = std::log(large.meanMs / small.meanMs) /
                                    std::log(secondPixels / referencePixels);
            }
            thirdExponents[worker] = exponents[worker];
            if (third) {
                const CostStats largest = timeAll(worker, all, plan.thirdWidth, plan.thirdHeight);
                if (large.meanMs > 0.0 && largest.meanMs > 0.0) {
                    thirdExponents[worker] = std::log(largest.meanMs / large.meanMs) /
                                             std::log(thirdPixels / secondPixels);
                }
            }
        });
    }
    for (std::thread& thread : threads) {
        thread.join();
    }
    for (std::size_t worker = 0; worker < plan.workers; ++worker) {
        table.setResolutionExponent(worker, exponents[worker]);
        if (third) {
            table.setResolutionLaw(worker, {secondPixels},
                                   {exponents[worker], thirdExponents[worker]});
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
    SamplingReport settings;
    if (!plan.settings.empty()) {
        sampleSettingCosts(table, plan, sampler, &settings);
    }
    if (report != nullptr) {
        report->seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        report->renders = renders.load() + settings.renders;
        report->failed = failed.load() + settings.failed;
        report->settingRenders = settings.renders;
        report->settingSeconds = settings.seconds;
        report->model = table.model();
    }
    return table;
}

void sampleSettingCosts(CostTable& table, const SamplingPlan& plan, const Sampler& sampler,
                        SamplingReport* report) {
    MARION_ASSERT(plan.workers == table.workerCount() && plan.layers == table.layers(),
                  "sampleSettingCosts(): the plan is for another table");
    MARION_ASSERT(plan.settings.size() == table.settings().size(),
                  "sampleSettingCosts(): the table has other settings than the plan");
    for (std::size_t s = 0; s < plan.settings.size(); ++s) {
        MARION_ASSERT(plan.settings[s].name == table.settings()[s].name,
                      "sampleSettingCosts(): the table has other settings than the plan");
    }
    MARION_ASSERT(plan.viewpoints >= 1 && plan.repetitions >= 1,
                  "sampleSettingCosts(): a plan needs viewpoints and repetitions");
    const auto start = std::chrono::steady_clock::now();
    const std::uint64_t all = table.maskCount() - 1;
    std::atomic<std::size_t> renders{0};
    std::atomic<std::size_t> failed{0};
    std::vector<std::vector<SettingCosts>> costs(plan.workers);
    std::vector<std::thread> threads;
    for (std::size_t worker = 0; worker < plan.workers; ++worker) {
        threads.emplace_back([&, worker] {
            const SettingRender render = [&](int view, int width, int height,
                                             const std::vector<SettingValue>& values) {
                ++renders;
                const double ms = sampler({worker, all, view, width, height, values});
                if (!std::isfinite(ms) || ms < 0.0) {
                    ++failed;
                }
                return ms;
            };
            for (const CostSetting& setting : plan.settings) {
                costs[worker].push_back(timeSetting(plan, setting, render));
            }
        });
    }
    for (std::thread& thread : threads) {
        thread.join();
    }
    for (std::size_t worker = 0; worker < plan.workers; ++worker) {
        for (std::size_t s = 0; s < plan.settings.size(); ++s) {
            table.setSettingCosts(worker, s, std::move(costs[worker][s].referenceMs),
                                  costs[worker][s].exponent);
        }
    }
    if (report != nullptr) {
        report->seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        report->renders = renders.load();
        report->failed = failed.load();
        report->settingRenders = renders.load();
        report->settingSeconds = report->seconds;
        report->model = table.model();
    }
}

} // namespace marion::balancer
