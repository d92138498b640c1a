#pragma once
// The server's counters and histograms, written in the Prometheus text
// format 0.0.4 for GET /metrics. Lock-free to update from any thread.

#include "FrameCache.h"
#include "Protocol.h"

#include <array>
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

namespace marion::server {

// A latency histogram with fixed bucket bounds in seconds.
class Histogram {
public:
    Histogram();
    void observe(double seconds) noexcept;
    // "# HELP", "# TYPE" and the _bucket/_sum/_count lines of `name`.
    void write(std::string& out, const char* name, const char* help) const;

private:
    static constexpr std::array<double, 14> BOUNDS{0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1,
                                                   0.2,   0.5,   1.0,   2.0,  5.0,  10.0, 30.0};
    std::array<std::atomic<std::uint64_t>, BOUNDS.size() + 1> mBuckets{};
    std::atomic<std::uint64_t> mCount{0};
    std::atomic<std::uint64_t> mSumMicros{0};
};

struct WorkerSample {
    int worker = 0;
    std::uint64_t frames = 0;
    std::size_t load = 0;
    std::uint64_t rebuilds = 0;
};

// The guided tours' figures (TourRegistry::stats(), network side).
struct TourStats {
    std::size_t tours = 0;
    std::size_t viewers = 0;
    std::uint64_t framesPresented = 0;  // frames of presenters, each sent to all its viewers
    std::uint64_t framesSent = 0;       // copies handed to viewers (before any skipping)
    std::uint64_t keyframeRequests = 0; // IDRs asked for by H.264 viewers that fell behind
};

class Metrics {
public:
    void countError(ErrorCode code) noexcept;
    // Render messages read from clients, answered or not.
    std::atomic<std::uint64_t> renderRequests{0};
    std::atomic<std::uint64_t> dropped{0};
    std::atomic<std::uint64_t> frameBytes{0};
    // Full-frame pixel copies on the host between the GPU and the socket;
    // the normal path has none (the encoder reads the mapped PBO).
    std::atomic<std::uint64_t> frameHostCopies{0};
    std::atomic<std::uint64_t> connectionsTotal{0};
    std::atomic<std::int64_t> connections{0};
    // Tour frames a slow viewer skipped (a newer one replaced it unsent).
    std::atomic<std::uint64_t> tourFramesSkipped{0};
    // Reprojection: provisional frames sent; warps not sent because they
    // would invent too much, or because the exact frame's render began (or
    // a newer render replaced it) first.
    std::atomic<std::uint64_t> reprojected{0};
    std::atomic<std::uint64_t> reprojectRefused{0};
    std::atomic<std::uint64_t> reprojectSkipped{0};
    // --deadline-ms: renders queued at a lower preset than asked; rendered
    // frames that met the deadline (queue, render and encode) or missed it.
    std::atomic<std::uint64_t> deadlineDegraded{0};
    std::atomic<std::uint64_t> deadlineMet{0};
    std::atomic<std::uint64_t> deadlineMissed{0};
    // H.264 frames sent, their IDRs and bytes (also in frameBytes).
    std::atomic<std::uint64_t> h264Frames{0};
    std::atomic<std::uint64_t> h264Keyframes{0};
    std::atomic<std::uint64_t> h264Bytes{0};
    Histogram h264EncodeSeconds;
    Histogram reprojectSeconds;
    Histogram renderSeconds;
    Histogram encodeSeconds;
    Histogram queueSeconds;

    [[nodiscard]] std::uint64_t errors(ErrorCode code) const noexcept;

    // Everything, with the per-worker, frame-cache and tour figures sampled
    // by the caller.
    [[nodiscard]] std::string prometheusText(const std::vector<WorkerSample>& workers,
                                             const FrameCacheStats& cache = {},
                                             const TourStats& tours = {}) const;

private:
    std::array<std::atomic<std::uint64_t>, ERROR_CODE_COUNT> mErrors{};
};

} // namespace marion::server
