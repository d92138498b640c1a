#pragma once
// Start-up sampling of the cost table (paper §5.4.2): every permutation of
// layer visibilities rendered from V viewpoints, R times each, at a
// reference resolution on every worker (devices may differ), plus the
// all-visible mask at a second (and a third) size for the resolution law, and again with
// each cost setting at each of its samples. With many layers, a bounded
// subset of masks is timed and an additive model fitted.

#include <marion/balancer/CostTable.h>

#include <functional>
#include <string>
#include <vector>

namespace marion::balancer {

struct SettingValue {
    std::string name;
    double value = 0.0;
};

struct SampleRequest {
    std::size_t worker = 0;
    std::uint64_t mask = 0;
    int viewpoint = 0; // 0..viewpoints-1, the sampler's own choice of views
    int width = 0;
    int height = 0;
    // Cost settings away from their baselines (all others at theirs).
    std::vector<SettingValue> settings;
};

// Renders one request on its worker and returns its duration in ms; a
// negative or non-finite result is a failed sample and is left out. Called
// concurrently for different workers, sequentially for one worker.
using Sampler = std::function<double(const SampleRequest&)>;

struct SamplingPlan {
    std::vector<std::string> layers; // from the scene's schema, in order
    std::size_t workers = 1;
    int viewpoints = 3;
    int repetitions = 3;
    int width = 320; // reference resolution
    int height = 180;
    int secondWidth = 640; // a second size, for the resolution exponent
    int secondHeight = 360;
    std::vector<CostSetting> settings; // from the scene's schema; may be empty
    // A third, larger size (0: none): the law goes on with the exponent
    // between the second and third beyond the second.
    int thirdWidth = 0;
    int thirdHeight = 0;
};

struct SamplingReport {
    double seconds = 0.0;
    // Of `seconds`, the part spent timing the settings (the slowest worker's).
    double settingSeconds = 0.0;
    std::size_t renders = 0;
    std::size_t settingRenders = 0; // of `renders`
    std::size_t failed = 0;
    CostModel model = CostModel::Full;
};

// Times the plan through `sampler`, one thread per worker: the masks and
// sizes, then the settings (sampleSettingCosts()).
[[nodiscard]] CostTable sampleCosts(const SamplingPlan& plan, const Sampler& sampler,
                                    SamplingReport* report = nullptr);

// Times only the plan's settings into `table`, which has the plan's layers,
// workers and settings (CostTable::withSettings()): at both sizes, each
// sample next to its baseline in alternating order so that drift cancels,
// differences within their noise taken as 0, and each setting's own
// resolution exponent. A server can serve from a table of masks alone
// while this runs.
void sampleSettingCosts(CostTable& table, const SamplingPlan& plan, const Sampler& sampler,
                        SamplingReport* report = nullptr);

// The masks sampled for `layerCount` layers: all 2^k when the full table
// fits, else none, each single layer and all (the additive model's support).
[[nodiscard]] std::vector<std::uint64_t> sampledMasks(std::size_t layerCount);

} // namespace marion::balancer
