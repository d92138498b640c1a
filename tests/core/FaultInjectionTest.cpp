// Fault injection (marion/core/FaultInjection.h): the specification grammar,
// which hits fire, and the processed-data cache's disk-error points, which
// must lose nothing: a failed write is logged, a failed read is a miss.
#include "TestSupport.h"

#include <marion/core/ContentHash.h>
#include <marion/core/Error.h>
#include <marion/core/FaultInjection.h>
#include <marion/data/Mesh.h>
#include <marion/data/ProcessedCache.h>

#include <gtest/gtest.h>

#include <vector>

namespace marion {
namespace {

// Every test leaves the registry empty, as the other tests expect it.
class FaultInjectionTest : public ::testing::Test {
protected:
    void TearDown() override { faults::configure(""); }

    static std::vector<bool> hits(std::string_view point, int worker, int count) {
        std::vector<bool> fired;
        for (int i = 0; i < count; ++i) {
            fired.push_back(faults::fire(point, worker));
        }
        return fired;
    }
};

TEST_F(FaultInjectionTest, NothingFiresUnlessConfigured) {
    EXPECT_EQ(faults::describe(), "");
    EXPECT_EQ(hits("render-throw", 0, 5), std::vector<bool>(5, false));
}

TEST_F(FaultInjectionTest, AfterAndTimesPickTheHitsThatFire) {
    faults::configure("render-throw:after=2:times=2");
    EXPECT_EQ(hits("render-throw", 0, 6),
              (std::vector<bool>{false, false, true, true, false, false}));
    faults::configure("encode-throw:times=0:after=1");
    EXPECT_EQ(hits("encode-throw", 3, 4), (std::vector<bool>{false, true, true, true}));
    faults::configure("cache-write");
    EXPECT_EQ(hits("cache-write", -1, 3), (std::vector<bool>{true, false, false}))
        << "by default a fault fires once, on the first hit";
}

TEST_F(FaultInjectionTest, AWorkerFaultCountsOnlyThatWorkersHits) {
    faults::configure("context-lost:worker=1:after=1");
    EXPECT_FALSE(faults::fire("context-lost", 0));
    EXPECT_FALSE(faults::fire("context-lost", 0));
    EXPECT_FALSE(faults::fire("context-lost", 1)) << "worker 1's first hit passes";
    EXPECT_FALSE(faults::fire("context-lost", 0));
    EXPECT_TRUE(faults::fire("context-lost", 1));
    EXPECT_FALSE(faults::fire("render-throw", 1)) << "another point is not configured";
}

TEST_F(FaultInjectionTest, SeveralFaultsAndTheirDescription) {
    faults::configure(" render-throw:worker=0 , cache-read:times=3,context-lost:after=4 ");
    EXPECT_EQ(faults::describe(), "render-throw:worker=0,cache-read:times=3,context-lost:after=4");
    EXPECT_TRUE(faults::fire("render-throw", 0));
    EXPECT_EQ(hits("cache-read", -1, 4), (std::vector<bool>{true, true, true, false}));
    faults::configure("");
    EXPECT_EQ(faults::describe(), "");
    EXPECT_FALSE(faults::fire("context-lost", 0));
}

TEST_F(FaultInjectionTest, BadSpecificationsSayWhatIsWrong) {
    const auto message = [](const char* spec) {
        try {
            faults::configure(spec);
        } catch (const ConfigError& error) {
            return std::string(error.what());
        }
        return std::string("(accepted)");
    };
    EXPECT_NE(message("gpu-melt").find("unknown point \"gpu-melt\""), std::string::npos);
    EXPECT_NE(message("gpu-melt").find("render-throw"), std::string::npos) << "lists the points";
    EXPECT_NE(message("render-throw:after=two").find("after must be a whole number"),
              std::string::npos);
    EXPECT_NE(message("render-throw:after=-1").find("whole number"), std::string::npos);
    EXPECT_NE(message("render-throw:when=now").find("unknown key \"when\""), std::string::npos);
    EXPECT_NE(message("render-throw:worker").find("not key=value"), std::string::npos);
    EXPECT_NE(message("render-throw,,cache-read").find("empty entry"), std::string::npos);
    EXPECT_NE(message("render-throw:after=99999999999999999999999").find("whole number"),
              std::string::npos)
        << "an overflowing count is refused, not wrapped";
    faults::configure("render-throw");
    EXPECT_THROW(faults::configure("render-throw:times=x"), ConfigError);
    EXPECT_EQ(faults::describe(), "render-throw") << "a refused specification changes nothing";
}

TEST_F(FaultInjectionTest, ACacheWriteErrorLosesNothingAndACacheReadErrorIsAMiss) {
    test::ScratchDir scratch;
    const ProcessedCache cache(scratch.path() / "cache");
    CellLayer layer;
    layer.name = "membrane";
    layer.kind = LayerKind::Surface;
    layer.mesh = std::make_shared<const Mesh>(makeIcosphere(1));
    layer.key = ContentHash().add("fault-injection").hex();

    faults::configure("cache-write");
    EXPECT_NO_THROW(cache.store(layer)) << "the cache is an optimisation: a failed write is logged";
    EXPECT_FALSE(std::filesystem::exists(cache.entryPath(layer.key)));
    cache.store(layer); // the disk works again
    ASSERT_TRUE(std::filesystem::exists(cache.entryPath(layer.key)));

    faults::configure("cache-read");
    CacheLookup lookup = CacheLookup::Hit;
    EXPECT_FALSE(cache.load(layer.key, LayerKind::Surface, &lookup));
    EXPECT_EQ(lookup, CacheLookup::Corrupt) << "an unreadable entry is rebuilt from the inputs";
    const auto again = cache.load(layer.key, LayerKind::Surface, &lookup);
    EXPECT_FALSE(again);
    EXPECT_EQ(lookup, CacheLookup::Miss) << "the unreadable entry was removed";
}

} // namespace
} // namespace marion
