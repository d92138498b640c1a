#pragma once
// The cost table of the paper's load balancing (§5.4.2): for every worker
// and every permutation of layer visibilities, how long a frame takes, from
// renders timed at start-up and refined by every frame served since. The
// balancer knows requests only by their visibility mask and pixel count; it
// knows nothing of how a frame is rendered, so it adapts to any scene.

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
};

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

    CostTable(std::vector<std::string> layers, std::size_t workers, double referencePixels);

    [[nodiscard]] const std::vector<std::string>& layers() const noexcept { return mLayers; }
    [[nodiscard]] std::size_t workerCount() const noexcept { return mWorkers.size(); }
    [[nodiscard]] double referencePixels() const noexcept { return mReferencePixels; }
    [[nodiscard]] CostModel model() const noexcept { return mModel; }
    // The number of visibility masks, 2^k.
    [[nodiscard]] std::uint64_t maskCount() const noexcept;

    // Start-up results. setEntry for a mask the table does not hold in full
    // mode aborts (a bug in the sampler's caller).
    void setEntry(std::size_t worker, std::uint64_t mask, CostStats stats);
    // Additive model: base cost and per-layer costs of `worker`, in ms at
    // the reference resolution.
    void setAdditive(std::size_t worker, double baseMs, std::vector<double> layerMs);
    // Frame time grows as pixels^exponent, fitted from samples at two or more
    // sizes (1 would be linear; fixed costs make it smaller).
    void setResolutionExponent(std::size_t worker, double exponent);

    [[nodiscard]] std::optional<CostStats> entry(std::size_t worker, std::uint64_t mask) const;
    [[nodiscard]] double resolutionExponent(std::size_t worker) const;

    // The estimated frame time of `request` on `worker`, in ms (>= 0). A
    // mask that was never timed is estimated by the mean of the worker's
    // timed entries.
    [[nodiscard]] double estimateMs(std::size_t worker, const RequestShape& request) const;

    // Online refinement: a measured frame time moves the entry of its mask
    // towards it (exponential moving average with weight `alpha`), after
    // scaling it to the reference resolution. Non-finite or negative
    // measurements are ignored.
    void refine(std::size_t worker, const RequestShape& request, double measuredMs,
                double alpha = 0.1);

    // {"model", "reference_pixels", "layers", "workers":[{"resolution_exponent",
    //  "entries":[{"mask","visible","mean_ms","spread_ms","samples"}]}]}
    [[nodiscard]] std::string toJson() const;
    // Reads what toJson() wrote; empty when the text is not such a table.
    [[nodiscard]] static std::optional<CostTable> fromJson(const std::string& text);

private:
    struct Worker {
        std::vector<CostStats> entries; // by mask, full model
        double baseMs = 0.0;            // additive model
        std::vector<double> layerMs;
        double exponent = 1.0;
    };
    [[nodiscard]] double referenceMs(const Worker& worker, std::uint64_t mask) const;

    std::vector<std::string> mLayers;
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
