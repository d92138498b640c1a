#include <marion/scene/Scene.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace marion {
namespace {

TEST(FrameReportTest, JsonHasNullsForNoLayerNoEffectAndUnknownTimes) {
    FrameReport report;
    report.passes.push_back({"membrane.surface", "membrane", "", -1.0});
    report.passes.push_back({"effects.fog", "", "fog", 0.25});
    report.passes.push_back({"present", "", "", 0.5});
    report.totalGpuMs = 0.75;
    const nlohmann::json json = nlohmann::json::parse(report.toJson());
    ASSERT_EQ(json["passes"].size(), 3u);
    EXPECT_EQ(json["passes"][0]["name"], "membrane.surface");
    EXPECT_EQ(json["passes"][0]["layer"], "membrane");
    EXPECT_TRUE(json["passes"][0]["effect"].is_null());
    EXPECT_TRUE(json["passes"][0]["gpu_ms"].is_null());
    EXPECT_TRUE(json["passes"][1]["layer"].is_null());
    EXPECT_EQ(json["passes"][1]["effect"], "fog");
    EXPECT_DOUBLE_EQ(json["passes"][1]["gpu_ms"].get<double>(), 0.25);
    EXPECT_DOUBLE_EQ(json["total_ms"].get<double>(), 0.75);
}

} // namespace
} // namespace marion
