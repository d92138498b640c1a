// The cost table and its start-up sampling (balancer/CostTable.h,
// CostSampling.h) against fake samplers whose durations are known.
#include <marion/balancer/CostSampling.h>
#include <marion/balancer/CostTable.h>

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <mutex>
#include <set>
#include <string>

namespace marion::balancer {
namespace {

std::vector<std::string> layers(std::size_t count) {
    std::vector<std::string> names;
    for (std::size_t i = 0; i < count; ++i) {
        names.push_back("layer" + std::to_string(i));
    }
    return names;
}

// A fake frame time: 2 ms fixed, per layer i (i + 1) x 3 ms, x device speed,
// growing as pixels^0.8.
double fakeMs(const SampleRequest& r, double speed = 1.0) {
    double ms = 2.0;
    for (int i = 0; i < 63; ++i) {
        if ((r.mask >> i) & 1u) {
            ms += 3.0 * (i + 1);
        }
    }
    const double pixels = static_cast<double>(r.width) * r.height;
    return ms * speed * std::pow(pixels / (320.0 * 180.0), 0.8);
}

TEST(CostTableTest, RobustStatsIgnoreOneWildSample) {
    const CostStats stats = robustStats({10, 11, 9, 10, 10, 10, 11, 9, 5000});
    EXPECT_NEAR(stats.meanMs, 10.0, 0.5);
    EXPECT_LT(stats.spreadMs, 2.0);
    EXPECT_EQ(stats.samples, 9u);
    const CostStats bad =
        robustStats({-1.0, static_cast<double>(NAN), static_cast<double>(INFINITY)});
    EXPECT_EQ(bad.samples, 0u);
    EXPECT_EQ(bad.meanMs, 0.0);
    EXPECT_EQ(robustStats({4.0}).meanMs, 4.0);
}

TEST(CostTableTest, SamplingFillsEveryMaskWithTheFakeDurations) {
    SamplingPlan plan{layers(3), 2, 2, 3, 320, 180, 640, 360};
    std::mutex mutex;
    std::set<std::uint64_t> seen;
    SamplingReport report;
    const CostTable table = sampleCosts(
        plan,
        [&](const SampleRequest& r) {
            const std::lock_guard lock(mutex);
            seen.insert(r.mask);
            return fakeMs(r, r.worker == 0 ? 1.0 : 2.0);
        },
        &report);
    EXPECT_EQ(table.model(), CostModel::Full);
    EXPECT_EQ(report.model, CostModel::Full);
    EXPECT_EQ(seen.size(), 8u);
    // 8 masks + the large size, V x R each, per worker.
    EXPECT_EQ(report.renders, 2u * (8 + 1) * 2 * 3);
    EXPECT_EQ(report.failed, 0u);
    for (std::uint64_t mask = 0; mask < 8; ++mask) {
        const SampleRequest r{0, mask, 0, 320, 180};
        EXPECT_NEAR(table.entry(0, mask)->meanMs, fakeMs(r), 1e-9) << mask;
        EXPECT_NEAR(table.entry(1, mask)->meanMs, 2.0 * fakeMs(r), 1e-9) << mask;
        EXPECT_EQ(table.entry(0, mask)->samples, 6u);
    }
    EXPECT_NEAR(table.resolutionExponent(0), 0.8, 1e-9);
    // Estimates follow the learned law at other sizes, not a linear one.
    const RequestShape big{7, 1280.0 * 720.0};
    EXPECT_NEAR(table.estimateMs(0, big), fakeMs({0, 7, 0, 1280, 720}), 1e-6);
}

// A frame of fixed costs plus costs per pixel is no power law: one exponent
// fitted on small frames underestimates large ones. A third size makes the
// law piecewise, and it is exact at every timed size.
TEST(CostTableTest, AThirdSizeMakesTheResolutionLawFollowFixedCosts) {
    const auto affine = [](const SampleRequest& r) {
        return 50.0 + 0.002 * static_cast<double>(r.width) * r.height;
    };
    SamplingPlan plan{layers(1), 1, 1, 1, 160, 90, 320, 180};
    const CostTable two = sampleCosts(plan, affine);
    plan.thirdWidth = 640;
    plan.thirdHeight = 360;
    SamplingReport report;
    const CostTable three = sampleCosts(plan, affine, &report);
    EXPECT_EQ(report.renders, 2u + 2); // two masks, then the second and third sizes
    for (const auto& [w, h] : {std::pair{160, 90}, std::pair{320, 180}, std::pair{640, 360}}) {
        EXPECT_NEAR(three.estimateMs(0, {1, double(w) * h}), affine({0, 1, 0, w, h}), 1e-9) << w;
    }
    // At 1280x720 the two-size law is further off than the three-size one.
    const double truth = affine({0, 1, 0, 1280, 720});
    const double error2 = std::abs(std::log(two.estimateMs(0, {1, 1280.0 * 720.0}) / truth));
    const double error3 = std::abs(std::log(three.estimateMs(0, {1, 1280.0 * 720.0}) / truth));
    EXPECT_LT(error3, 0.5 * error2);
    EXPECT_GT(three.resolutionScale(0, 1280.0 * 720.0), two.resolutionScale(0, 1280.0 * 720.0));
    // Below the reference the first exponent holds; the law reads back.
    EXPECT_NEAR(three.resolutionScale(0, 160.0 * 90.0), 1.0, 1e-12);
    EXPECT_TRUE(std::isfinite(three.resolutionScale(0, 0.0)));
    const std::optional<CostTable> back = CostTable::fromJson(three.toJson());
    ASSERT_TRUE(back);
    EXPECT_EQ(back->estimateMs(0, {1, 1280.0 * 720.0}), three.estimateMs(0, {1, 1280.0 * 720.0}));
}

TEST(CostTableTest, ManyLayersUseAnAdditiveModelOnABoundedSubset) {
    const std::size_t k = 12; // 4096 masks: above the full-table limit
    SamplingPlan plan{layers(k), 1, 1, 1, 320, 180, 640, 360};
    SamplingReport report;
    const CostTable table = sampleCosts(
        plan, [](const SampleRequest& r) { return fakeMs(r); }, &report);
    EXPECT_EQ(table.model(), CostModel::Additive);
    EXPECT_EQ(report.renders, k + 2 + 1); // none, each single, all; all at the second size
    // The fake is additive, so every mask is estimated exactly.
    for (const std::uint64_t mask : {0ull, 1ull, 0b101ull, 0xfffull, 0x800ull}) {
        EXPECT_NEAR(table.estimateMs(0, {mask, 320.0 * 180.0}), fakeMs({0, mask, 0, 320, 180}),
                    1e-6)
            << mask;
    }
}

TEST(CostTableTest, HardCasesStayFinite) {
    // k = 0: one mask.
    const CostTable none =
        sampleCosts({{}, 1, 1, 2, 320, 180, 640, 360}, [](const SampleRequest&) { return 5.0; });
    EXPECT_EQ(none.maskCount(), 1u);
    EXPECT_EQ(none.entry(0, 0)->meanMs, 5.0);
    // All durations zero: estimates are 0, the exponent a sane default.
    const CostTable zero = sampleCosts({layers(2), 1, 1, 1, 320, 180, 640, 360},
                                       [](const SampleRequest&) { return 0.0; });
    EXPECT_EQ(zero.estimateMs(0, {3, 1e6}), 0.0);
    EXPECT_TRUE(std::isfinite(zero.resolutionExponent(0)));
    // A sampler that fails every time.
    SamplingReport report;
    const CostTable failing = sampleCosts(
        {layers(1), 1, 1, 1, 320, 180, 640, 360}, [](const SampleRequest&) { return -1.0; },
        &report);
    EXPECT_EQ(report.failed, report.renders);
    EXPECT_EQ(failing.entry(0, 1)->samples, 0u);
    // Absurd request shapes.
    CostTable table(layers(2), 1, 320.0 * 180.0);
    table.setEntry(0, 3, {10.0, 1.0, 3});
    for (const double pixels :
         {0.0, -5.0, static_cast<double>(NAN), static_cast<double>(INFINITY), 1e300}) {
        const double ms = table.estimateMs(0, {3, pixels});
        EXPECT_TRUE(std::isfinite(ms)) << pixels;
        EXPECT_GE(ms, 0.0) << pixels;
    }
    EXPECT_FALSE(table.entry(0, 4)); // a mask with layers the table does not have
    // A mask never timed weighs the mean of the timed ones, not nothing.
    table.setEntry(0, 1, {30.0, 1.0, 3});
    EXPECT_DOUBLE_EQ(table.estimateMs(0, {2, 320.0 * 180.0}), 20.0);
}

TEST(CostTableTest, OnlineRefinementConvergesToTheNewDuration) {
    CostTable table(layers(2), 1, 100.0);
    table.setEntry(0, 1, {10.0, 0.5, 9});
    table.setResolutionExponent(0, 1.0);
    for (int i = 0; i < 100; ++i) {
        table.refine(0, {1, 200.0}, 60.0); // 30 ms at the reference size
    }
    EXPECT_NEAR(table.estimateMs(0, {1, 100.0}), 30.0, 0.01);
    EXPECT_NEAR(table.estimateMs(0, {1, 200.0}), 60.0, 0.02);
    table.refine(0, {1, 100.0}, static_cast<double>(NAN));
    table.refine(0, {1, 100.0}, -3.0);
    EXPECT_NEAR(table.estimateMs(0, {1, 100.0}), 30.0, 0.01);
    EXPECT_EQ(table.entry(0, 2)->meanMs, 0.0); // other masks' entries untouched
}

// The device slows down by half as much again (thermal throttling, a second
// tenant): frames of two masks are enough for the estimates of every mask
// to follow, and a later speed-up is followed back.
TEST(CostTableTest, DriftEveryMaskSharesIsFollowedForMasksNeverAskedFor) {
    CostTable table(layers(2), 1, 100.0);
    const double timed[] = {4.0, 10.0, 20.0, 40.0};
    for (std::uint64_t mask = 0; mask < 4; ++mask) {
        table.setEntry(0, mask, {timed[mask], 0.5, 9});
    }
    for (int i = 0; i < 60; ++i) {
        table.refine(0, {1, 100.0}, 1.5 * 10.0);
        table.refine(0, {2, 100.0}, 1.5 * 20.0);
    }
    EXPECT_NEAR(table.drift(0), 1.5, 0.1);
    for (std::uint64_t mask = 0; mask < 4; ++mask) {
        EXPECT_NEAR(table.estimateMs(0, {mask, 100.0}) / timed[mask], 1.5, 0.1) << mask;
    }
    for (int i = 0; i < 60; ++i) {
        table.refine(0, {1, 100.0}, 10.0);
        table.refine(0, {2, 100.0}, 20.0);
    }
    for (std::uint64_t mask = 0; mask < 4; ++mask) {
        EXPECT_NEAR(table.estimateMs(0, {mask, 100.0}) / timed[mask], 1.0, 0.1) << mask;
    }
    // One wild frame moves the drift by at most e^alpha.
    const double before = table.drift(0);
    table.refine(0, {3, 100.0}, 1e9);
    EXPECT_LE(table.drift(0), before * std::exp(0.1) * 1.000001);
    table.refine(0, {3, 100.0}, 0.0);
    EXPECT_TRUE(std::isfinite(table.drift(0)));
}

TEST(CostTableTest, JsonRoundTripsAndRejectsOtherText) {
    CostTable table(layers(2), 2, 57600.0);
    table.setEntry(1, 2, {12.5, 0.25, 9});
    table.setResolutionExponent(1, 0.7);
    const std::optional<CostTable> back = CostTable::fromJson(table.toJson());
    ASSERT_TRUE(back);
    EXPECT_EQ(back->layers(), table.layers());
    EXPECT_EQ(back->entry(1, 2)->meanMs, 12.5);
    EXPECT_EQ(back->entry(1, 2)->samples, 9u);
    EXPECT_DOUBLE_EQ(back->resolutionExponent(1), 0.7);
    EXPECT_EQ(back->toJson(), table.toJson());
    for (const char* text :
         {"", "{}", "[1]",
          R"({"layers":["a"],"workers":[],"reference_pixels":1,"model":"full"})"}) {
        EXPECT_FALSE(CostTable::fromJson(text)) << text;
    }
}

// Three settings on top of fakeMs, each of a kind the scene's effects have:
// a strength that switches a pass on (any value but 0 adds 5 ms), a sample
// count that matters only while that pass is on (0.25 ms a sample), and a
// blur radius of layer 1 (0.5 ms a pixel of radius while the layer is
// visible, counted from its default of 6, so 0 saves 3 ms; the masks are
// timed at the defaults). A fourth changes nothing. What they add grows
// linearly with pixels, the masks as pixels^0.8.
std::vector<CostSetting> fakeSettings() {
    return {{"fx.strength", 0.0, {1.0}, 0.0, -1, -1},
            {"fx.samples", 16.0, {1.0, 64.0}, std::nullopt, -1, 0},
            {"layer1.blur", 6.0, {0.0, 32.0}, 0.0, 1, -1},
            {"fx.colour", 0.5, {1.0}, std::nullopt, -1, -1}};
}

double valueIn(const SampleRequest& r, const std::string& name, double baseline) {
    for (const SettingValue& s : r.settings) {
        if (s.name == name) {
            return s.value;
        }
    }
    return baseline;
}

double fakeWithSettings(const SampleRequest& r) {
    double ms = fakeMs(r);
    const double pixels = static_cast<double>(r.width) * r.height / (320.0 * 180.0);
    if (valueIn(r, "fx.strength", 0.0) != 0.0) {
        ms += (5.0 + 0.25 * valueIn(r, "fx.samples", 16.0)) * pixels;
    }
    if ((r.mask >> 1) & 1u) {
        ms += 0.5 * (valueIn(r, "layer1.blur", 6.0) - 6.0) * pixels;
    }
    return ms;
}

RequestShape shapeWith(std::uint64_t mask, double strength, double samples, double blur) {
    return {mask, 320.0 * 180.0, {strength, samples, blur, 0.5}};
}

TEST(CostTableTest, SettingsAddTheirTimedCostsWhereTheyMatter) {
    SamplingPlan plan{layers(2), 1, 2, 2, 320, 180, 640, 360, fakeSettings()};
    std::mutex mutex;
    std::vector<SampleRequest> seen;
    SamplingReport report;
    const CostTable table = sampleCosts(
        plan,
        [&](const SampleRequest& r) {
            const std::lock_guard lock(mutex);
            seen.push_back(r);
            return fakeWithSettings(r);
        },
        &report);
    // 4 masks + the second size, 2 x 2 each; and at both sizes, 2 x 2 times
    // each setting's baseline and its 6 values in all.
    EXPECT_EQ(report.settingRenders, 2u * 4 * (4 + 6));
    EXPECT_EQ(report.renders, (4u + 1) * 4 + report.settingRenders);
    EXPECT_GE(report.settingSeconds, 0.0);
    EXPECT_LE(report.settingSeconds, report.seconds);
    // Settings are timed on the all-visible mask, and a gated one with its
    // gate on.
    for (const SampleRequest& r : seen) {
        if (r.settings.empty()) {
            continue;
        }
        EXPECT_EQ(r.mask, 3u);
        if (valueIn(r, "fx.samples", 16.0) != 16.0) {
            EXPECT_EQ(valueIn(r, "fx.strength", 0.0), 1.0);
        }
    }
    // What each adds at its samples: the fake's own figures.
    EXPECT_NEAR(table.settingCosts(0, 0)[0], 5.0 + 4.0, 1e-9); // on, at 16 samples
    EXPECT_NEAR(table.settingCosts(0, 1)[0], 0.25 * (1.0 - 16.0), 1e-9);
    EXPECT_NEAR(table.settingCosts(0, 1)[1], 0.25 * (64.0 - 16.0), 1e-9);
    EXPECT_NEAR(table.settingCosts(0, 2)[0], -3.0, 1e-9);
    EXPECT_NEAR(table.settingCosts(0, 2)[1], 13.0, 1e-9);
    EXPECT_NEAR(table.settingCosts(0, 3)[0], 0.0, 1e-9);
    // Each setting's own resolution law, learned from the two sizes.
    for (std::size_t s = 0; s < 3; ++s) {
        EXPECT_NEAR(table.settingExponent(0, s), 1.0, 1e-9) << s;
    }
    EXPECT_NEAR(table.resolutionExponent(0), 0.8, 1e-9);

    // Estimates match the fake where it is linear between timed points, at
    // the step of a switch, and where a setting does not matter.
    const auto fake = [](std::uint64_t mask, double strength, double samples, double blur,
                         int width = 320, int height = 180) {
        return fakeWithSettings(
            {0,
             mask,
             0,
             width,
             height,
             {{"fx.strength", strength}, {"fx.samples", samples}, {"layer1.blur", blur}}});
    };
    for (const std::uint64_t mask : {0ull, 1ull, 2ull, 3ull}) {
        for (const double strength : {0.0, 0.01, 1.0}) {
            for (const double samples : {1.0, 16.0, 40.0, 64.0}) {
                for (const double blur : {0.0, 6.0, 12.0, 32.0}) {
                    EXPECT_NEAR(table.estimateMs(0, shapeWith(mask, strength, samples, blur)),
                                fake(mask, strength, samples, blur), 1e-9)
                        << mask << " " << strength << " " << samples << " " << blur;
                }
            }
        }
    }
    // The resolution law scales what settings add as well.
    RequestShape big = shapeWith(3, 1.0, 64.0, 32.0);
    big.pixels = 1280.0 * 720.0;
    EXPECT_NEAR(table.estimateMs(0, big), fake(3, 1.0, 64.0, 32.0, 1280, 720), 1e-6);
    // Beyond the outermost sample the cost is held, never extrapolated.
    EXPECT_NEAR(table.estimateMs(0, shapeWith(3, 1.0, 500.0, 6.0)), fake(3, 1.0, 64.0, 6.0), 1e-9);
    // No settings, or non-finite ones, are the baselines.
    EXPECT_NEAR(table.estimateMs(0, {3, 320.0 * 180.0}), fake(3, 0.0, 16.0, 6.0), 1e-9);
    EXPECT_NEAR(table.estimateMs(0, shapeWith(3, static_cast<double>(NAN), 16.0, 6.0)),
                fake(3, 0.0, 16.0, 6.0), 1e-9);
}

// Hard case: the device slows down while it is sampled (thermal drift, a
// second tenant) and timings are noisy. A setting that changes nothing must
// come out at 0, not at the drift between its renders and the baseline's;
// a real cost must come out at its size.
TEST(CostTableTest, SettingTimingsCancelDriftAndLeaveNoiseOut) {
    std::vector<CostSetting> settings = {{"fx.nothing", 0.0, {1.0}, std::nullopt, -1, -1},
                                         {"fx.real", 0.0, {1.0}, 0.0, -1, -1}};
    SamplingPlan plan{layers(2), 1, 4, 4, 320, 180, 640, 360, settings};
    std::mutex mutex;
    double drift = 0.0;
    std::uint64_t noise = 12345;
    const CostTable table = sampleCosts(plan, [&](const SampleRequest& r) {
        const std::lock_guard lock(mutex);
        drift += 0.5; // every render 0.5 ms slower than the one before
        noise = noise * 6364136223846793005ull + 1442695040888963407ull;
        const double jitter = static_cast<double>(noise >> 40) / static_cast<double>(1 << 24);
        const double pixels = static_cast<double>(r.width) * r.height / (320.0 * 180.0);
        return fakeMs(r) + drift + 2.0 * (jitter - 0.5) +
               20.0 * pixels * valueIn(r, "fx.real", 0.0);
    });
    EXPECT_EQ(table.settingCosts(0, 0)[0], 0.0);
    // 20 ms at the reference size: within the drift of one render pair.
    EXPECT_NEAR(table.settingCosts(0, 1)[0], 20.0, 1.5);
    EXPECT_NEAR(table.settingExponent(0, 1), 1.0, 0.1);
    for (const double ms : {table.settingCosts(0, 0)[0], table.settingCosts(0, 1)[0]}) {
        EXPECT_TRUE(std::isfinite(ms));
    }
}

// A layer's setting scales with what the layer costs in the request's mask:
// layer 1 costs 12 ms alone but 6 ms behind layer 0 (occluded), and its blur
// saves half a ms a pixel of radius of each 6 ms it costs. Timed on the
// all-visible mask (3 ms saved at radius 0), the saving alone is 6 ms, and
// never more than the layer costs.
TEST(CostTableTest, ALayersSettingScalesWithWhatTheLayerCostsInTheMask) {
    const auto occluded = [](const SampleRequest& r) {
        const bool front = (r.mask & 1u) != 0;
        const bool back = (r.mask & 2u) != 0;
        const double layer1 = back ? (front ? 6.0 : 12.0) : 0.0;
        return 2.0 + (front ? 5.0 : 0.0) + layer1 +
               0.5 * (valueIn(r, "layer1.blur", 6.0) - 6.0) * layer1 / 6.0;
    };
    SamplingPlan plan{
        layers(2), 1, 1, 1, 320, 180, 640, 360, {{"layer1.blur", 6.0, {0.0, 32.0}, 0.0, 1, -1}}};
    const CostTable table = sampleCosts(plan, occluded);
    for (const std::uint64_t mask : {0ull, 1ull, 2ull, 3ull}) {
        for (const double blur : {0.0, 6.0, 19.0, 32.0}) {
            const RequestShape shape{mask, 320.0 * 180.0, {blur}};
            EXPECT_NEAR(table.estimateMs(0, shape),
                        occluded({0, mask, 0, 320, 180, {{"layer1.blur", blur}}}), 1e-9)
                << mask << " " << blur;
        }
    }
}

// Hard case: a saving timed larger than the layer's whole cost (noise, or a
// layer mostly hidden in the all-visible mask) never takes an estimate
// below the mask without that layer.
TEST(CostTableTest, ALayersSettingsNeverSaveMoreThanTheLayerCosts) {
    CostTable table(layers(2), 1, 100.0, {{"layer1.step", 0.1, {0.4}, std::nullopt, 1, -1}});
    const double entries[] = {2.0, 7.0, 14.0, 13.0};
    for (std::uint64_t mask = 0; mask < 4; ++mask) {
        table.setEntry(0, mask, {entries[mask], 0.1, 4});
    }
    table.setSettingCosts(0, 0, {-20.0});
    EXPECT_DOUBLE_EQ(table.estimateMs(0, {3, 100.0, {0.4}}), 7.0);  // all but layer 1
    EXPECT_DOUBLE_EQ(table.estimateMs(0, {2, 100.0, {0.4}}), 2.0);  // nothing visible
    EXPECT_DOUBLE_EQ(table.estimateMs(0, {1, 100.0, {0.4}}), 7.0);  // layer 1 hidden
    EXPECT_DOUBLE_EQ(table.estimateMs(0, {3, 100.0, {0.1}}), 13.0); // the baseline
}

// A server serves from the table of masks while the settings are timed:
// timing them later gives the same table as timing everything at once.
TEST(CostTableTest, SettingsTimedLaterEqualSettingsTimedAtOnce) {
    SamplingPlan plan{layers(2), 2, 2, 2, 320, 180, 640, 360, fakeSettings()};
    const CostTable atOnce = sampleCosts(plan, fakeWithSettings);
    SamplingPlan masksOnly = plan;
    masksOnly.settings.clear();
    const CostTable masks = sampleCosts(masksOnly, fakeWithSettings);
    EXPECT_TRUE(masks.settings().empty());
    CostTable later = masks.withSettings(plan.settings);
    // Before the settings are timed they add nothing.
    EXPECT_EQ(later.estimateMs(1, shapeWith(3, 1.0, 64.0, 32.0)),
              masks.estimateMs(1, shapeWith(3, 1.0, 64.0, 32.0)));
    SamplingReport report;
    sampleSettingCosts(later, plan, fakeWithSettings, &report);
    EXPECT_EQ(report.renders, 2u * 2 * 4 * (4 + 6)); // workers x sizes x rounds x renders
    EXPECT_EQ(report.settingRenders, report.renders);
    EXPECT_EQ(later.toJson(), atOnce.toJson());
}

TEST(CostTableTest, RefinementTakesOffWhatSettingsAdd) {
    CostTable table(layers(2), 1, 100.0, fakeSettings());
    table.setEntry(0, 3, {10.0, 0.5, 9});
    table.setSettingCosts(0, 0, {9.0});
    // The frame now takes 30 ms with the effect on (the table said 19).
    const RequestShape on{3, 100.0, {1.0, 16.0, 6.0, 0.5}};
    for (int i = 0; i < 200; ++i) {
        table.refine(0, on, 30.0);
    }
    EXPECT_NEAR(table.estimateMs(0, on), 30.0, 0.05);
    // Without the effect the estimate is less by what it adds (x the drift).
    EXPECT_NEAR(table.estimateMs(0, on) - table.estimateMs(0, {3, 100.0}), 9.0 * table.drift(0),
                1e-9);
    // A setting timed dearer than a frame took leaves the entry at 0, not
    // below, and the estimate follows through the drift.
    for (int i = 0; i < 400; ++i) {
        table.refine(0, on, 2.0);
    }
    EXPECT_GE(table.entry(0, 3)->meanMs, 0.0);
    EXPECT_NEAR(table.estimateMs(0, on), 2.0, 0.05);
    EXPECT_GE(table.estimateMs(0, {3, 100.0, {1.0}}), 0.0);
}

TEST(CostTableTest, CostSettingsThatCannotDescribeATableAreRejected) {
    EXPECT_EQ(checkCostSettings(fakeSettings(), 2), "");
    EXPECT_NE(checkCostSettings(fakeSettings(), 1), ""); // layer 1 of 1
    std::vector<CostSetting> twice = fakeSettings();
    twice[3].name = "fx.strength";
    EXPECT_NE(checkCostSettings(twice, 2).find("twice"), std::string::npos);
    std::vector<CostSetting> self = fakeSettings();
    self[1].gate = 1;
    EXPECT_NE(checkCostSettings(self, 2), "");
    std::vector<CostSetting> chained = fakeSettings();
    chained[0].gate = 3;
    EXPECT_NE(checkCostSettings(chained, 2), "");
    std::vector<CostSetting> untimed = fakeSettings();
    untimed[0].samples.clear();
    EXPECT_NE(checkCostSettings(untimed, 2).find("never timed"), std::string::npos);
    std::vector<CostSetting> nan = fakeSettings();
    nan[2].samples[1] = static_cast<double>(NAN);
    EXPECT_NE(checkCostSettings(nan, 2).find("finite"), std::string::npos);
    EXPECT_NE(checkCostSettings({{"", 0.0, {}, std::nullopt, -1, -1}}, 0), "");
}

TEST(CostTableTest, JsonRoundTripsTheSettings) {
    CostTable table(layers(2), 2, 57600.0, fakeSettings());
    table.setEntry(0, 3, {12.5, 0.25, 9});
    table.setSettingCosts(1, 1, {-3.75, 12.0});
    table.setSettingCosts(0, 2, {-3.0, 13.0});
    const std::optional<CostTable> back = CostTable::fromJson(table.toJson());
    ASSERT_TRUE(back);
    ASSERT_EQ(back->settings().size(), 4u);
    EXPECT_EQ(back->settings()[1].gate, 0);
    EXPECT_EQ(back->settings()[2].layer, 1);
    EXPECT_EQ(back->settings()[2].off, 0.0);
    EXPECT_FALSE(back->settings()[3].off);
    EXPECT_EQ(back->settingCosts(1, 1), (std::vector<double>{-3.75, 12.0}));
    EXPECT_EQ(back->toJson(), table.toJson());
    const RequestShape shape = shapeWith(3, 1.0, 64.0, 32.0);
    EXPECT_EQ(back->estimateMs(0, shape), table.estimateMs(0, shape));
    // A table whose settings name a layer or gate it does not have is not one.
    std::string text = table.toJson();
    const std::string gate = R"("gate":"fx.strength")";
    text.replace(text.find(gate), gate.size(), R"("gate":"fx.nothing")");
    EXPECT_FALSE(CostTable::fromJson(text));
}

} // namespace
} // namespace marion::balancer
