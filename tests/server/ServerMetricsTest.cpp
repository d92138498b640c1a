// The server's Prometheus text (server/src/Metrics.h): well-formed, with
// cumulative histogram buckets whose +Inf bucket equals the count.
#include "Metrics.h"

#include <gtest/gtest.h>

#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace marion::server {
namespace {

// name{labels} -> value for every sample line; fails on a malformed line.
std::map<std::string, double> samples(const std::string& text) {
    std::map<std::string, double> result;
    std::istringstream lines(text);
    std::string line;
    while (std::getline(lines, line)) {
        if (line.rfind("# HELP ", 0) == 0 || line.rfind("# TYPE ", 0) == 0) {
            continue;
        }
        const std::size_t space = line.rfind(' ');
        EXPECT_NE(space, std::string::npos) << line;
        EXPECT_NE(line.front(), '#') << line;
        result[line.substr(0, space)] = std::stod(line.substr(space + 1));
    }
    return result;
}

TEST(ServerMetricsTest, CountersAndGaugesAppearWithTheirLabels) {
    Metrics metrics;
    metrics.countError(ErrorCode::BadJson);
    metrics.countError(ErrorCode::BadJson);
    metrics.countError(ErrorCode::Overloaded);
    metrics.dropped += 3;
    metrics.connections += 2;
    const auto values = samples(metrics.prometheusText({{0, 5, 1}, {1, 7, 0}}));
    EXPECT_EQ(values.at("marion_errors_total{code=\"bad_json\"}"), 2.0);
    EXPECT_EQ(values.at("marion_errors_total{code=\"overloaded\"}"), 1.0);
    EXPECT_EQ(values.at("marion_errors_total{code=\"internal\"}"), 0.0);
    EXPECT_EQ(values.at("marion_dropped_total"), 3.0);
    EXPECT_EQ(values.at("marion_frames_total{worker=\"1\"}"), 7.0);
    EXPECT_EQ(values.at("marion_worker_load{worker=\"0\"}"), 1.0);
    EXPECT_EQ(values.at("marion_connections"), 2.0);
    EXPECT_EQ(values.at("marion_frame_host_copies_total"), 0.0);
}

TEST(ServerMetricsTest, HistogramBucketsAreCumulativeAndAgreeWithTheCount) {
    Metrics metrics;
    for (const double seconds : {0.0005, 0.003, 0.003, 0.04, 2.5, 100.0, -1.0}) {
        metrics.renderSeconds.observe(seconds);
    }
    const std::string text = metrics.prometheusText({});
    const auto values = samples(text);
    EXPECT_EQ(values.at("marion_render_seconds_bucket{le=\"0.001\"}"), 2.0); // incl. the -1
    EXPECT_EQ(values.at("marion_render_seconds_bucket{le=\"0.005\"}"), 4.0);
    EXPECT_EQ(values.at("marion_render_seconds_bucket{le=\"0.05\"}"), 5.0);
    EXPECT_EQ(values.at("marion_render_seconds_bucket{le=\"30\"}"), 6.0);
    EXPECT_EQ(values.at("marion_render_seconds_bucket{le=\"+Inf\"}"), 7.0);
    EXPECT_EQ(values.at("marion_render_seconds_count"), 7.0);
    EXPECT_NEAR(values.at("marion_render_seconds_sum"), 102.5465, 1e-6);
    EXPECT_NE(text.find("# TYPE marion_render_seconds histogram"), std::string::npos);
}

TEST(ServerMetricsTest, ObservationsFromManyThreadsAreAllCounted) {
    Metrics metrics;
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t) {
        threads.emplace_back([&] {
            for (int i = 0; i < 1000; ++i) {
                metrics.encodeSeconds.observe(0.002);
                metrics.countError(ErrorCode::RateLimited);
            }
        });
    }
    for (std::thread& thread : threads) {
        thread.join();
    }
    const auto values = samples(metrics.prometheusText({}));
    EXPECT_EQ(values.at("marion_encode_seconds_count"), 4000.0);
    EXPECT_EQ(values.at("marion_errors_total{code=\"rate_limited\"}"), 4000.0);
}

} // namespace
} // namespace marion::server
