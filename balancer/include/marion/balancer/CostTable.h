#pragma once
// The cost table of the paper's load balancing (§5.4.2): for every worker
// and every permutation of layer visibilities, how long a frame takes, from
// renders timed at start-up and refined by every frame served since. The
// balancer knows requests only by their visibility mask, pixel count and the
// values of the settings the scene says change frame time; it knows nothing
// of how a frame is rendered, so it adapts to any scene.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace marion::balancer {

// What the balancer knows of a request.
struct RequestShape {
    std::uint64_t mask = 0; // bit i: layer i of the table's layers is visible
    double pixels = 0.0;    // pixels rendered (after any resolution scale)
    // Value of each of the table's settings, in its order; missing or
    // non-finite ones are at their baseline.
    std::vector<double> settings;
};

// A parameter whose value changes the frame time: an effect's strength or
// sample count, a blur radius, a ray-marching step. The masks are timed with
// every setting at its baseline; at start-up the all-visible mask is timed
// again with the setting at each of `samples`, and the difference is what
// the setting adds. Other values are interpolated linearly between the
// timed ones and the baseline, and held beyond the outermost. A value equal
// to `off` costs what `off` was timed at (0 there skips a pass, so 0.01
// costs what 1 does, not a hundredth of it). A layer's setting adds in
// proportion to what the layer adds to the request's mask against what it
// adds to the all-visible one (a volume behind surfaces costs less, and so
// does its step): a setting never saves more than its layer costs.
struct CostSetting {
    std::string name;
    double baseline = 0.0;       // the value the masks are timed at
    std::vector<double> samples; // the values timed besides the baseline
    std::optional<double> off;   // the value that skips the work, if any
    int layer = -1;              // matters only while this layer is visible; -1: always
    // Matters only while setting `gate` is away from its baseline (a sample
    // count needs its effect on), and is timed with the gate at its first
    // sample; -1: no gate. A gate has no gate of its own.
    int gate = -1;
};

// Why `settings` cannot describe a table of `layerCount` layers (a name
// twice, a gate or layer out of range, a non-finite value, a gated gate);
// empty when they can.
[[nodiscard]] std::string checkCostSettings(const std::vector<CostSetting>& settings,
                                            std::size_t layerCount);

struct CostStats {
    double meanMs = 0.0;   // robust mean at the reference resolution
    double spreadMs = 0.0; // robust spread (scaled median absolute deviation)
    std::size_t samples = 0;
};

// How the table was filled: every mask timed, or a subset with an additive
// model (a base cost plus one cost per visible layer) for the rest.
enum class CostModel : std::uint8_t { Full, Additive };

class CostTable {
public:
    // At most this many layers: masks are 64-bit, and 2^k entries per worker
    // are kept only up to FULL_TABLE_LIMIT (beyond it the additive model).
    static constexpr std::size_t MAX_LAYERS = 63;
    static constexpr std::size_t FULL_TABLE_LIMIT = 1024;
    // The drift factor stays within these.
    static constexpr double MIN_DRIFT = 1e-3;
    static constexpr double MAX_DRIFT = 1e3;

    // Aborts when checkCostSettings() objects (a bug in the caller).
    CostTable(std::vector<std::string> layers, std::size_t workers, double referencePixels,
              std::vector<CostSetting> settings = {});

    [[nodiscard]] const std::vector<std::string>& layers() const noexcept { return mLayers; }
    [[nodiscard]] const std::vector<CostSetting>& settings() const noexcept { return mSettings; }
    [[nodiscard]] std::size_t workerCount() const noexcept { return mWorkers.size(); }
    [[nodiscard]] double referencePixels() const noexcept { return mReferencePixels; }
    [[nodiscard]] CostModel model() const noexcept { return mModel; }
    // The number of visibility masks, 2^k.
    [[nodiscard]] std::uint64_t maskCount() const noexcept;
    // A copy with `settings` instead of this table's, none of them timed yet
    // (they add nothing until setSettingCosts()).
    [[nodiscard]] CostTable withSettings(std::vector<CostSetting> settings) const;

    // Start-up results. setEntry for a mask the table does not hold in full
    // mode aborts (a bug in the sampler's caller).
    void setEntry(std::size_t worker, std::uint64_t mask, CostStats stats);
    // Additive model: base cost and per-layer costs of `worker`, in ms at
    // the reference resolution.
    void setAdditive(std::size_t worker, double baseMs, std::vector<double> layerMs);
    // Frame time grows as pixels^exponent, fitted from samples at two or more
    // sizes (1 would be linear; fixed costs make it smaller).
    void setResolutionExponent(std::size_t worker, double exponent);
    // A piecewise law through more sizes: exponents[0] from the reference
    // size (and below it) up to larger[0] pixels, exponents[i] from
    // larger[i - 1] to larger[i], the last beyond. Fixed costs weigh less the
    // larger the frame, so one exponent fitted on small frames
    // underestimates large ones. exponents has one more element than larger,
    // which rises from above the reference; else this aborts.
    void setResolutionLaw(std::size_t worker, std::vector<double> larger,
                          std::vector<double> exponents);
    // Frame time at `pixels` over frame time at the reference size.
    [[nodiscard]] double resolutionScale(std::size_t worker, double pixels) const;
    // What setting `setting` adds on `worker` at each of its samples, in ms at
    // the reference resolution (negative when it saves time), growing as
    // pixels^exponent (its own: an effect's cost is per pixel, a mask's has
    // fixed parts).
    void setSettingCosts(std::size_t worker, std::size_t setting, std::vector<double> deltaMs,
                         double exponent = 1.0);

    [[nodiscard]] std::optional<CostStats> entry(std::size_t worker, std::uint64_t mask) const;
    [[nodiscard]] double resolutionExponent(std::size_t worker) const;
    // The factor online refinement has found the worker to drift by (1 as
    // sampled).
    [[nodiscard]] double drift(std::size_t worker) const;
    [[nodiscard]] const std::vector<double>& settingCosts(std::size_t worker,
                                                          std::size_t setting) const;
    [[nodiscard]] double settingExponent(std::size_t worker, std::size_t setting) const;
    // What the settings of `request` add to its mask's estimate on `worker`,
    // in ms at its pixels.
    [[nodiscard]] double settingsMs(std::size_t worker, const RequestShape& request) const;

    // The estimated frame time of `request` on `worker`, in ms (>= 0): the
    // entry of its mask scaled to its pixels, plus what its settings add. A
    // mask that was never timed is estimated by the mean of the worker's
    // timed entries.
    [[nodiscard]] double estimateMs(std::size_t worker, const RequestShape& request) const;

    // Online refinement from a measured frame time. First the worker's drift
    // factor, which multiplies every estimate, moves by `alpha` x the log of
    // the frame's error (at most 1): what every mask shares (thermal state,
    // other tenants) is followed within tens of frames, even for masks seldom
    // asked for. Then the entry of the frame's mask moves towards the frame
    // (an exponential moving average of weight alpha / 4), after taking off
    // the drift, what the request's settings add and its size. Non-finite or
    // negative measurements are ignored.
    void refine(std::size_t worker, const RequestShape& request, double measuredMs,
                double alpha = 0.1);

    // {"model", "reference_pixels", "layers", "settings":[{"name", "baseline",
    //  "samples", "off", "layer", "gate"}], "workers":[{"resolution_exponent", "resolution_law":
    //  {"pixels", "exponents"},
    //  "base_ms", "layer_ms", "setting_ms", "setting_exponent", "drift",
    //  "entries":[{"mask", "visible",
    //  "mean_ms", "spread_ms", "samples"}]}]}
    [[nodiscard]] std::string toJson() const;
    // Reads what toJson() wrote; empty when the text is not such a table.
    [[nodiscard]] static std::optional<CostTable> fromJson(const std::string& text);

private:
    struct Worker {
        std::vector<CostStats> entries; // by mask, full model
        double baseMs = 0.0;            // additive model
        std::vector<double> layerMs;
        double exponent = 1.0;                      // from the reference size up to lawPixels[0]
        std::vector<double> lawPixels;              // where the next exponent takes over
        std::vector<double> lawExponents;           // beyond each of lawPixels
        std::vector<std::vector<double>> settingMs; // by setting, by sample
        std::vector<double> settingExponent;        // by setting
        double drift = 1.0;                         // online refinement's common factor
    };
    [[nodiscard]] double referenceMs(const Worker& worker, std::uint64_t mask) const;

    [[nodiscard]] double settingMs(const Worker& worker, std::size_t setting, double value) const;
    [[nodiscard]] double scaleOf(const Worker& worker, double pixels) const;
    [[nodiscard]] double layerShare(const Worker& worker, int layer, std::uint64_t mask) const;

    std::vector<std::string> mLayers;
    std::vector<CostSetting> mSettings;
    std::vector<Worker> mWorkers;
    double mReferencePixels = 1.0;
    CostModel mModel = CostModel::Full;
};

// Robust statistics of timing samples: the mean of the middle half (a 25 %
// trimmed mean, at least one sample off each end from three samples on) and
// 1.4826 x the median absolute deviation. One wild sample
// (a page fault, a context switch) moves neither much.
[[nodiscard]] CostStats robustStats(std::vector<double> samplesMs);

} // namespace marion::balancer
