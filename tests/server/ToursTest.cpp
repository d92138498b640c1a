#include "Tours.h"

#include <marion/core/Error.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <string>
#include <vector>

namespace marion::server {
namespace {

SharedJpeg bytesOf(std::size_t size) {
    return std::make_shared<const std::vector<std::uint8_t>>(size, std::uint8_t{0});
}

// A tour frame: its JPEG, and a unit unless `unit` is false.
TourFrame frameOf(bool unit, bool keyframe = false) {
    TourFrame frame;
    frame.header = std::make_shared<const std::string>("{}");
    frame.jpeg = bytesOf(100);
    if (unit) {
        frame.unitHeader = std::make_shared<const std::string>("{}");
        frame.unit = bytesOf(10);
        frame.keyframe = keyframe;
    }
    return frame;
}

TEST(TourChainTest, AJpegViewerTakesEveryJpegAndAsksForNothing) {
    TourChain chain(false);
    for (const bool keyframe : {true, false}) {
        const TourChain::Choice choice = chain.take(frameOf(true, keyframe), false);
        EXPECT_FALSE(choice.unit);
        EXPECT_FALSE(choice.requestKeyframe);
    }
}

TEST(TourChainTest, AnH264ViewerStartsOnAKeyframeAndThenTakesEveryUnit) {
    TourChain chain(true);
    // Joined: predicted units before the first IDR are shown as JPEG, and
    // each asks for one.
    TourChain::Choice choice = chain.take(frameOf(true), false);
    EXPECT_FALSE(choice.unit);
    EXPECT_TRUE(choice.requestKeyframe);
    choice = chain.take(frameOf(true, true), false);
    EXPECT_TRUE(choice.unit);
    EXPECT_FALSE(choice.requestKeyframe);
    for (int i = 0; i < 3; ++i) {
        choice = chain.take(frameOf(true), false);
        EXPECT_TRUE(choice.unit);
        EXPECT_FALSE(choice.requestKeyframe);
    }
}

TEST(TourChainTest, FallingBehindBreaksTheChainUntilTheNextKeyframe) {
    TourChain chain(true);
    ASSERT_TRUE(chain.take(frameOf(true, true), false).unit);
    ASSERT_TRUE(chain.take(frameOf(true), false).unit);
    // The last unit still waits: this one cannot follow it, and replaces it
    // with its JPEG, so the waiting unit never reaches the decoder either.
    TourChain::Choice choice = chain.take(frameOf(true), true);
    EXPECT_FALSE(choice.unit);
    EXPECT_TRUE(choice.requestKeyframe);
    // Caught up, but predicted from a unit it never got.
    choice = chain.take(frameOf(true), false);
    EXPECT_FALSE(choice.unit);
    EXPECT_TRUE(choice.requestKeyframe);
    // A keyframe restarts it, even over a waiting JPEG.
    choice = chain.take(frameOf(true, true), true);
    EXPECT_TRUE(choice.unit);
    EXPECT_FALSE(choice.requestKeyframe);
    EXPECT_TRUE(chain.take(frameOf(true), false).unit);
}

TEST(TourChainTest, AJpegFrameReplacingAWaitingUnitBreaksTheChain) {
    TourChain chain(true);
    ASSERT_TRUE(chain.take(frameOf(true, true), false).unit);
    // A cached frame (no unit) while the IDR waits: it replaces the IDR.
    TourChain::Choice choice = chain.take(frameOf(false), true);
    EXPECT_FALSE(choice.unit);
    EXPECT_FALSE(choice.requestKeyframe) << "no stream encoded this frame to ask";
    choice = chain.take(frameOf(true), false);
    EXPECT_FALSE(choice.unit);
    EXPECT_TRUE(choice.requestKeyframe);
}

TEST(TourChainTest, AJpegFrameBetweenUnitsKeepsTheChain) {
    TourChain chain(true);
    ASSERT_TRUE(chain.take(frameOf(true, true), false).unit);
    // Sent, not replaced: the decoder has every unit so far.
    EXPECT_FALSE(chain.take(frameOf(false), false).unit);
    EXPECT_TRUE(chain.take(frameOf(true), false).unit);
    // Its decoder lost its place all the same (a join with "keyframe").
    chain.restart();
    EXPECT_FALSE(chain.take(frameOf(true), false).unit);
}

class FakeViewer final : public TourViewer {
public:
    void showTourFrame(const TourFrame& frame) override { frames.push_back(frame); }
    void sendTourText(std::string message) override { texts.push_back(std::move(message)); }
    std::vector<TourFrame> frames;
    std::vector<std::string> texts;
};

H264Options encoderOptions() {
    H264Options options;
    options.encoder = "libx264";
    return options;
}

class TourRegistryTest : public ::testing::Test {
protected:
    void SetUp() override {
        const std::vector<std::string> encoders = H264Encoder::available();
        if (std::find(encoders.begin(), encoders.end(), "libx264") == encoders.end()) {
            GTEST_SKIP() << "this libavcodec has no libx264";
        }
    }

    TourRegistry::VideoFactory factory() {
        return [this] {
            ++made;
            return std::make_shared<VideoStream>(encoderOptions());
        };
    }

    TourRegistry tours;
    int made = 0;
};

TEST_F(TourRegistryTest, AStreamLivesWhileTheTourHasH264Viewers) {
    const auto presenter = std::make_shared<FakeViewer>();
    const TourStart started = tours.start(presenter);
    EXPECT_EQ(tours.videoOf(presenter.get()), nullptr);

    const auto jpegViewer = std::make_shared<FakeViewer>();
    const auto joined = tours.join(started.id, jpegViewer);
    ASSERT_TRUE(joined);
    EXPECT_FALSE(joined->video);
    EXPECT_EQ(tours.videoOf(presenter.get()), nullptr) << "no H.264 viewer yet";

    const auto first = std::make_shared<FakeViewer>();
    const auto second = std::make_shared<FakeViewer>();
    EXPECT_TRUE(tours.join(started.id, first, factory())->video);
    const std::shared_ptr<VideoStream> stream = tours.videoOf(presenter.get());
    ASSERT_NE(stream, nullptr);
    EXPECT_TRUE(tours.join(started.id, second, factory())->video);
    EXPECT_EQ(tours.videoOf(presenter.get()), stream) << "one stream for all its viewers";
    EXPECT_EQ(made, 1);

    tours.leave(started.id, first.get());
    EXPECT_EQ(tours.videoOf(presenter.get()), stream);
    tours.leave(started.id, second.get());
    EXPECT_EQ(tours.videoOf(presenter.get()), nullptr) << "the last H.264 viewer took it along";
    EXPECT_EQ(tours.videoOf(jpegViewer.get()), nullptr) << "a viewer presents nothing";
}

TEST_F(TourRegistryTest, AStreamThatCannotStartLeavesTheViewerOnJpeg) {
    const auto presenter = std::make_shared<FakeViewer>();
    const TourStart started = tours.start(presenter);
    const auto viewer = std::make_shared<FakeViewer>();
    const auto joined = tours.join(started.id, viewer, []() -> std::shared_ptr<VideoStream> {
        throw ImageError("no encoder today");
    });
    ASSERT_TRUE(joined);
    EXPECT_FALSE(joined->video);
    EXPECT_EQ(tours.videoOf(presenter.get()), nullptr);
}

TEST_F(TourRegistryTest, FramesCarryTheirUnitAndKeyframeRequestsAreRateLimited) {
    const auto presenter = std::make_shared<FakeViewer>();
    const TourStart started = tours.start(presenter);
    const auto viewer = std::make_shared<FakeViewer>();
    ASSERT_TRUE(tours.join(started.id, viewer, factory()));

    const TourRegistry::Unit unit{R"({"type":"frame","id":7,"codec":"h264"})", bytesOf(10), true};
    tours.present(presenter.get(), R"({"type":"frame","id":7,"codec":"jpeg"})", bytesOf(100),
                  &unit);
    ASSERT_EQ(viewer->frames.size(), 1u);
    const TourFrame& frame = viewer->frames.back();
    EXPECT_NE(frame.header->find("\"tour\":\"" + started.id + "\""), std::string::npos);
    EXPECT_NE(frame.unitHeader->find("\"codec\":\"h264\""), std::string::npos);
    EXPECT_NE(frame.unitHeader->find("\"tour\":\"" + started.id + "\""), std::string::npos);
    EXPECT_EQ(frame.unit, unit.bytes);
    EXPECT_TRUE(frame.keyframe);

    // The join counted as this second's request; the viewers that fall
    // behind meanwhile wait for it.
    tours.requestKeyframe(started.id);
    tours.requestKeyframe(started.id);
    EXPECT_EQ(tours.stats().keyframeRequests, 0u);

    // A late joiner is shown the last frame, its JPEG only.
    const auto late = std::make_shared<FakeViewer>();
    ASSERT_TRUE(tours.join(started.id, late, factory()));
    ASSERT_EQ(late->frames.size(), 1u);
    EXPECT_EQ(late->frames.back().unit, nullptr);
    EXPECT_EQ(late->frames.back().jpeg->size(), 100u);
}

} // namespace
} // namespace marion::server
