#include "Metrics.h"

#include <cmath>
#include <cstdio>

namespace marion::server {

namespace {

void header(std::string& out, const char* name, const char* type, const char* help) {
    out += "# HELP ";
    out += name;
    out += ' ';
    out += help;
    out += "\n# TYPE ";
    out += name;
    out += ' ';
    out += type;
    out += '\n';
}

void sample(std::string& out, const char* name, const std::string& labels, double value) {
    char number[64];
    std::snprintf(number, sizeof number, "%.17g", value);
    out += name;
    out += labels;
    out += ' ';
    out += number;
    out += '\n';
}

void sample(std::string& out, const char* name, const std::string& labels, std::uint64_t value) {
    out += name;
    out += labels;
    out += ' ';
    out += std::to_string(value);
    out += '\n';
}

} // namespace

Histogram::Histogram() = default;

void Histogram::observe(double seconds) noexcept {
    if (!(seconds >= 0.0)) {
        seconds = 0.0;
    }
    std::size_t bucket = 0;
    while (bucket < BOUNDS.size() && seconds > BOUNDS[bucket]) {
        ++bucket;
    }
    mBuckets[bucket].fetch_add(1, std::memory_order_relaxed);
    mCount.fetch_add(1, std::memory_order_relaxed);
    mSumMicros.fetch_add(static_cast<std::uint64_t>(std::llround(seconds * 1.0e6)),
                         std::memory_order_relaxed);
}

void Histogram::write(std::string& out, const char* name, const char* help) const {
    header(out, name, "histogram", help);
    const std::string bucket = std::string(name) + "_bucket";
    std::uint64_t cumulative = 0;
    for (std::size_t i = 0; i <= BOUNDS.size(); ++i) {
        cumulative += mBuckets[i].load(std::memory_order_relaxed);
        char le[32];
        if (i < BOUNDS.size()) {
            std::snprintf(le, sizeof le, "%g", BOUNDS[i]);
        } else {
            std::snprintf(le, sizeof le, "+Inf");
        }
        sample(out, bucket.c_str(), std::string("{le=\"") + le + "\"}", cumulative);
    }
    // The count is the +Inf bucket's, so the two agree even while other
    // threads observe.
    sample(out, (std::string(name) + "_sum").c_str(), "",
           static_cast<double>(mSumMicros.load(std::memory_order_relaxed)) * 1.0e-6);
    sample(out, (std::string(name) + "_count").c_str(), "", cumulative);
}

void Metrics::countError(ErrorCode code) noexcept {
    mErrors[static_cast<std::size_t>(code)].fetch_add(1, std::memory_order_relaxed);
}

std::uint64_t Metrics::errors(ErrorCode code) const noexcept {
    return mErrors[static_cast<std::size_t>(code)].load(std::memory_order_relaxed);
}

std::string Metrics::prometheusText(const std::vector<WorkerSample>& workers,
                                    const FrameCacheStats& cache, const TourStats& tours) const {
    std::string out;
    out.reserve(4096);
    header(out, "marion_frames_total", "counter", "Frames rendered and sent, by worker.");
    for (const WorkerSample& worker : workers) {
        sample(out, "marion_frames_total", "{worker=\"" + std::to_string(worker.worker) + "\"}",
               worker.frames);
    }
    header(out, "marion_errors_total", "counter", "Error answers sent to clients, by code.");
    for (std::size_t i = 0; i < ERROR_CODE_COUNT; ++i) {
        sample(out, "marion_errors_total",
               std::string("{code=\"") + errorCodeName(static_cast<ErrorCode>(i)) + "\"}",
               mErrors[i].load(std::memory_order_relaxed));
    }
    header(out, "marion_render_requests_total", "counter",
           "Render messages read from clients (each is answered with a frame, dropped or an "
           "error).");
    sample(out, "marion_render_requests_total", "", renderRequests.load(std::memory_order_relaxed));
    header(out, "marion_dropped_total", "counter",
           "Renders replaced by a newer one from the same connection while queued.");
    sample(out, "marion_dropped_total", "", dropped.load(std::memory_order_relaxed));
    renderSeconds.write(out, "marion_render_seconds",
                        "GL time of a frame on its worker, read-back included.");
    encodeSeconds.write(out, "marion_encode_seconds",
                        "Encoding time of a frame (its JPEG, its H.264 unit, or both).");
    h264EncodeSeconds.write(out, "marion_h264_encode_seconds",
                            "H.264 conversion and encoding time of a frame.");
    queueSeconds.write(out, "marion_queue_seconds",
                       "Time from reading a render request to a worker taking it.");
    header(out, "marion_frame_bytes_total", "counter",
           "Picture bytes sent to clients (JPEG and H.264).");
    sample(out, "marion_frame_bytes_total", "", frameBytes.load(std::memory_order_relaxed));
    header(out, "marion_h264_frames_total", "counter", "Frames sent as H.264 access units.");
    sample(out, "marion_h264_frames_total", "", h264Frames.load(std::memory_order_relaxed));
    header(out, "marion_h264_keyframes_total", "counter",
           "H.264 frames that were IDRs (first frames, size changes, requests, lost units).");
    sample(out, "marion_h264_keyframes_total", "", h264Keyframes.load(std::memory_order_relaxed));
    header(out, "marion_h264_bytes_total", "counter", "Bytes of the H.264 frames sent.");
    sample(out, "marion_h264_bytes_total", "", h264Bytes.load(std::memory_order_relaxed));
    header(out, "marion_frame_host_copies_total", "counter",
           "Full-frame pixel copies on the host between GPU and socket (0 on the normal path).");
    sample(out, "marion_frame_host_copies_total", "",
           frameHostCopies.load(std::memory_order_relaxed));
    header(out, "marion_worker_load", "gauge", "Renders queued or in flight, by worker.");
    for (const WorkerSample& worker : workers) {
        sample(out, "marion_worker_load", "{worker=\"" + std::to_string(worker.worker) + "\"}",
               static_cast<std::uint64_t>(worker.load));
    }
    header(out, "marion_worker_rebuilds_total", "counter",
           "Workers rebuilt (a new context, the data uploaded again) after losing their context.");
    for (const WorkerSample& worker : workers) {
        sample(out, "marion_worker_rebuilds_total",
               "{worker=\"" + std::to_string(worker.worker) + "\"}", worker.rebuilds);
    }
    header(out, "marion_connections", "gauge", "Open WebSocket connections.");
    sample(out, "marion_connections", "",
           static_cast<double>(connections.load(std::memory_order_relaxed)));
    header(out, "marion_connections_total", "counter", "WebSocket connections accepted.");
    sample(out, "marion_connections_total", "", connectionsTotal.load(std::memory_order_relaxed));

    header(out, "marion_frame_cache_hits_total", "counter",
           "Renders answered from the frame cache without rendering.");
    sample(out, "marion_frame_cache_hits_total", "", cache.hits);
    header(out, "marion_frame_cache_shared_total", "counter",
           "Renders answered by another connection's render of the same state in flight.");
    sample(out, "marion_frame_cache_shared_total", "", cache.shared);
    header(out, "marion_frame_cache_misses_total", "counter",
           "Renders the frame cache could not answer (rendered).");
    sample(out, "marion_frame_cache_misses_total", "", cache.misses);
    header(out, "marion_frame_cache_evictions_total", "counter",
           "Frames evicted to keep the cache within its bytes.");
    sample(out, "marion_frame_cache_evictions_total", "", cache.evictions);
    header(out, "marion_frame_cache_bytes", "gauge", "Bytes held by the frame cache.");
    sample(out, "marion_frame_cache_bytes", "", static_cast<std::uint64_t>(cache.bytes));
    header(out, "marion_frame_cache_entries", "gauge", "Frames held by the frame cache.");
    sample(out, "marion_frame_cache_entries", "", static_cast<std::uint64_t>(cache.entries));
    header(out, "marion_reprojected_total", "counter",
           "Provisional frames answered by warping a cached frame of a nearby camera.");
    sample(out, "marion_reprojected_total", "", reprojected.load(std::memory_order_relaxed));
    header(out, "marion_reproject_refused_total", "counter",
           "Warps not sent: they would have invented too much of the frame.");
    sample(out, "marion_reproject_refused_total", "",
           reprojectRefused.load(std::memory_order_relaxed));
    header(out, "marion_reproject_skipped_total", "counter",
           "Warps not made or not sent: the exact render began, or a newer render replaced it.");
    sample(out, "marion_reproject_skipped_total", "",
           reprojectSkipped.load(std::memory_order_relaxed));
    reprojectSeconds.write(out, "marion_reproject_seconds",
                           "GPU time of a warp: decoding, warping, filling, read-back.");
    header(out, "marion_deadline_degraded_total", "counter",
           "Renders queued at a lower quality preset than asked to meet --deadline-ms.");
    sample(out, "marion_deadline_degraded_total", "",
           deadlineDegraded.load(std::memory_order_relaxed));
    header(out, "marion_deadline_frames_total", "counter",
           "Frames rendered under --deadline-ms, by whether queue, render and encode met it.");
    sample(out, "marion_deadline_frames_total", "{outcome=\"met\"}",
           deadlineMet.load(std::memory_order_relaxed));
    sample(out, "marion_deadline_frames_total", "{outcome=\"missed\"}",
           deadlineMissed.load(std::memory_order_relaxed));
    header(out, "marion_tours", "gauge", "Guided tours being presented.");
    sample(out, "marion_tours", "", static_cast<std::uint64_t>(tours.tours));
    header(out, "marion_tour_viewers", "gauge", "Connections watching a tour.");
    sample(out, "marion_tour_viewers", "", static_cast<std::uint64_t>(tours.viewers));
    header(out, "marion_tour_frames_total", "counter",
           "Presenters' frames shown to their tours (each rendered once).");
    sample(out, "marion_tour_frames_total", "", tours.framesPresented);
    header(out, "marion_tour_frames_skipped_total", "counter",
           "Tour frames a slow viewer skipped (replaced unsent by a newer one).");
    sample(out, "marion_tour_frames_skipped_total", "",
           tourFramesSkipped.load(std::memory_order_relaxed));
    header(out, "marion_tour_keyframe_requests_total", "counter",
           "IDRs of a tour's H.264 stream asked for by viewers that fell behind.");
    sample(out, "marion_tour_keyframe_requests_total", "", tours.keyframeRequests);
    return out;
}

} // namespace marion::server
