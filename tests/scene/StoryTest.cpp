// Presets and stories (pipeline/scene/Story.h): evaluation at and between
// keyframes, colours in linear light, visibility as a fade, the camera by
// slerp, one-keyframe stories and zero-length segments, and every malformed
// preset or story refused with what and why.

#include <marion/core/Error.h>
#include <marion/scene/Story.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

using namespace marion;

namespace {

std::shared_ptr<const ParameterSchema> schema() {
    auto s = std::make_shared<ParameterSchema>();
    s->add({"membrane.visible", ParameterType::Bool, 0, 1, true, "membrane", "show"});
    s->add({"membrane.opacity", ParameterType::Number, 0, 1, 0.8, "membrane", "opacity"});
    s->add({"membrane.colour", ParameterType::Colour, 0, 1, glm::vec3(0.0f), "membrane", "c"});
    s->add({"effects.fog", ParameterType::Number, 0, 1, 0.0, "effects", "fog"});
    s->add({"effects.ao_samples", ParameterType::Integer, 1, 64, 16.0, "effects", "samples"});
    s->add({"effects.outline", ParameterType::Bool, 0, 1, false, "effects", "a switch"});
    return s;
}

ViewPreset preset(const std::string& name, glm::vec3 eye, ViewPreset::Parameters values = {}) {
    ViewPreset p;
    p.name = name;
    p.camera.eye = eye;
    p.camera.target = glm::vec3(0.0f);
    p.camera.up = glm::vec3(0.0f, 0.0f, 1.0f);
    p.camera.fovDeg = 40.0f;
    p.parameters = std::move(values);
    return p;
}

// A: from -y at distance 10, fog 0, membrane shown, black; B: from +x at
// distance 20, fog 1, membrane hidden, white, 64 samples, the switch on.
std::vector<ViewPreset> twoPresets() {
    return {preset("a", {0.0f, -10.0f, 0.0f}), preset("b", {20.0f, 0.0f, 0.0f},
                                                      {{"effects.fog", 1.0},
                                                       {"membrane.visible", false},
                                                       {"membrane.colour", glm::vec3(1.0f)},
                                                       {"effects.ao_samples", 64.0},
                                                       {"effects.outline", true}})};
}

Story twoStepStory(Easing easing = Easing::Linear) {
    // a held 1 s, 2 s to b, b held 1 s: 4 s in all.
    return Story("tour", {{"a", 0.0, Easing::Linear, 1.0}, {"b", 2.0, easing, 1.0}}, twoPresets(),
                 schema());
}

float distance(const Camera& camera) {
    return glm::length(camera.eye - camera.target);
}

} // namespace

TEST(StoryTest, AtTheKeyframesTheStateIsExactlyThePreset) {
    const Story story = twoStepStory();
    EXPECT_DOUBLE_EQ(story.duration(), 4.0);
    for (const double t : {0.0, 0.5, 1.0}) {
        const StoryFrame frame = story.evaluate(t);
        EXPECT_EQ(frame.parameters.number("effects.fog"), 0.0) << t;
        EXPECT_TRUE(frame.parameters.flag("membrane.visible")) << t;
        EXPECT_EQ(frame.camera.eye, glm::vec3(0.0f, -10.0f, 0.0f)) << t;
    }
    for (const double t : {3.0, 3.5, 4.0, 99.0}) {
        const StoryFrame frame = story.evaluate(t);
        EXPECT_EQ(frame.parameters.number("effects.fog"), 1.0) << t;
        EXPECT_FALSE(frame.parameters.flag("membrane.visible")) << t;
        EXPECT_EQ(frame.parameters.integer("effects.ao_samples"), 64) << t;
        EXPECT_EQ(frame.camera.eye, glm::vec3(20.0f, 0.0f, 0.0f)) << t;
    }
    // Before the start: the start.
    EXPECT_EQ(story.evaluate(-5.0).camera.eye, glm::vec3(0.0f, -10.0f, 0.0f));
}

TEST(StoryTest, BetweenKeyframesNumbersInterpolateAndSwitchesFlipHalfWay) {
    const Story story = twoStepStory();
    const StoryFrame quarter = story.evaluate(1.5);
    EXPECT_NEAR(quarter.parameters.number("effects.fog"), 0.25, 1e-12);
    EXPECT_EQ(quarter.parameters.integer("effects.ao_samples"), 28); // 16 + 48/4, rounded
    EXPECT_FALSE(quarter.parameters.flag("effects.outline"));
    EXPECT_TRUE(story.evaluate(2.5).parameters.flag("effects.outline"));
}

TEST(StoryTest, ColoursInterpolateInLinearLight) {
    const StoryFrame half = twoStepStory().evaluate(2.0);
    // Half the light of white is sRGB 0.735, not 0.5.
    const glm::vec3 c = half.parameters.colour("membrane.colour");
    EXPECT_NEAR(c.r, 0.7354, 1e-3);
    EXPECT_FLOAT_EQ(c.r, c.g);
    EXPECT_FLOAT_EQ(c.g, c.b);
}

TEST(StoryTest, ALayerThatDisappearsFadesThroughItsOpacity) {
    const Story story = twoStepStory();
    double previous = 0.8;
    for (int i = 1; i < 20; ++i) {
        const double t = 1.0 + 2.0 * i / 20.0;
        const StoryFrame frame = story.evaluate(t);
        EXPECT_TRUE(frame.parameters.flag("membrane.visible")) << t;
        const double opacity = frame.parameters.number("membrane.opacity");
        EXPECT_NEAR(opacity, 0.8 * (1.0 - i / 20.0), 1e-12) << t;
        EXPECT_LT(opacity, previous) << t;
        previous = opacity;
    }
    // Arrived: hidden, with the preset's own opacity.
    EXPECT_FALSE(story.evaluate(3.0).parameters.flag("membrane.visible"));
    EXPECT_DOUBLE_EQ(story.evaluate(3.0).parameters.number("membrane.opacity"), 0.8);
}

TEST(StoryTest, TheCameraTurnsBySlerpWhileItsDistanceInterpolates) {
    const Story story = twoStepStory();
    const Camera half = story.evaluate(2.0).camera;
    EXPECT_NEAR(distance(half), 15.0f, 1e-4f);
    // Half-way round the quarter turn from -y to +x, at the target's height.
    const glm::vec3 direction = glm::normalize(half.eye - half.target);
    EXPECT_NEAR(direction.x, std::sqrt(0.5f), 1e-4f);
    EXPECT_NEAR(direction.y, -std::sqrt(0.5f), 1e-4f);
    EXPECT_NEAR(direction.z, 0.0f, 1e-4f);
    EXPECT_NO_THROW(half.validate());
    // The angle grows evenly with linear easing.
    float last = 0.0f;
    for (int i = 1; i <= 10; ++i) {
        const Camera c = story.evaluate(1.0 + 0.2 * i).camera;
        const float angle = std::acos(
            std::clamp(glm::dot(glm::normalize(c.eye), glm::vec3(0.0f, -1.0f, 0.0f)), -1.0f, 1.0f));
        EXPECT_NEAR(angle - last, 3.14159265f / 20.0f, 1e-3f) << i;
        last = angle;
    }
}

TEST(StoryTest, EasingsStartAndEndAtTheKeyframesAndNeverGoBack) {
    for (const Easing easing :
         {Easing::Linear, Easing::EaseIn, Easing::EaseOut, Easing::EaseInOut, Easing::Step}) {
        EXPECT_EQ(ease(easing, 0.0), 0.0) << easingName(easing);
        EXPECT_EQ(ease(easing, 1.0), 1.0) << easingName(easing);
        double previous = 0.0;
        for (int i = 0; i <= 100; ++i) {
            const double e = ease(easing, i / 100.0);
            EXPECT_GE(e, previous) << easingName(easing) << " " << i;
            previous = e;
        }
        EXPECT_EQ(ease(easing, std::nan("")), 0.0);
    }
    EXPECT_NEAR(ease(Easing::EaseInOut, 0.5), 0.5, 1e-12);
    EXPECT_LT(twoStepStory(Easing::EaseIn).evaluate(1.5).parameters.number("effects.fog"), 0.25);
}

TEST(StoryTest, OneKeyframeAndZeroLengthSegments) {
    const Story still("still", {{"b", 0.0, Easing::Linear, 0.0}}, twoPresets(), schema());
    EXPECT_EQ(still.duration(), 0.0);
    EXPECT_EQ(still.evaluate(0.0).parameters.number("effects.fog"), 1.0);
    EXPECT_EQ(still.evaluate(10.0).parameters.number("effects.fog"), 1.0);

    // a, then b at once (no transition, no hold), then 2 s back to a.
    const Story cut("cut",
                    {{"a", 0.0, Easing::Linear, 1.0},
                     {"b", 0.0, Easing::Linear, 0.0},
                     {"a", 2.0, Easing::Linear, 0.0}},
                    twoPresets(), schema());
    EXPECT_DOUBLE_EQ(cut.duration(), 3.0);
    EXPECT_EQ(cut.evaluate(0.999).parameters.number("effects.fog"), 0.0);
    EXPECT_EQ(cut.evaluate(1.0).parameters.number("effects.fog"), 1.0); // the later step wins
    EXPECT_NEAR(cut.evaluate(2.0).parameters.number("effects.fog"), 0.5, 1e-12);
    EXPECT_EQ(cut.evaluate(3.0).parameters.number("effects.fog"), 0.0);
    EXPECT_THROW((void)cut.evaluate(std::nan("")), ConfigError);
    EXPECT_THROW((void)cut.evaluate(std::numeric_limits<double>::infinity()), ConfigError);
}

TEST(StoryTest, EvaluationIsDeterministic) {
    const Story a = twoStepStory(Easing::EaseInOut);
    const Story b = twoStepStory(Easing::EaseInOut);
    for (int i = 0; i <= 40; ++i) {
        const StoryFrame x = a.evaluate(0.1 * i);
        const StoryFrame y = b.evaluate(0.1 * i);
        EXPECT_EQ(x.parameters.canonical(), y.parameters.canonical());
        EXPECT_EQ(x.camera.eye, y.camera.eye);
    }
}

TEST(StoryTest, PresetsAndStoriesParseAndBadOnesSayWhatAndWhy) {
    const auto s = schema();
    const ViewPreset p = parseViewPreset(
        R"({"name": "close", "camera": {"eye": [0, -5, 1], "target": [0, 0, 0], "fov_deg": 30},
            "parameters": {"effects.fog": 0.4, "membrane.colour": "#ff0000",
                           "membrane.visible": false}})",
        *s);
    EXPECT_EQ(p.name, "close");
    EXPECT_EQ(p.camera.fovDeg, 30.0f);
    EXPECT_EQ(p.camera.up, glm::vec3(0.0f, 0.0f, 1.0f));
    EXPECT_EQ(std::get<double>(p.parameters.at("effects.fog")), 0.4);
    EXPECT_EQ(std::get<glm::vec3>(p.parameters.at("membrane.colour")), glm::vec3(1, 0, 0));
    EXPECT_FALSE(std::get<bool>(p.parameters.at("membrane.visible")));

    const auto refusal = [&](const std::string& json) {
        try {
            (void)parseViewPreset(json, *s, "close.json");
        } catch (const ConfigError& error) {
            return std::string(error.what());
        }
        return std::string("(accepted)");
    };
    const std::string camera = R"("camera": {"eye": [0, -5, 1], "target": [0, 0, 0]})";
    EXPECT_NE(refusal("{").find("close.json: not valid JSON"), std::string::npos);
    EXPECT_NE(refusal(R"({"camera": {}})").find("\"name\""), std::string::npos);
    EXPECT_NE(refusal(R"({"name": "x", "camera": {"eye": [0, 0, 0], "target": [0, 0, 0]}})")
                  .find("close.json: camera:"),
              std::string::npos);
    EXPECT_NE(refusal(R"({"name": "x", )" + camera + R"(, "parameters": {"effects.fgo": 1}})")
                  .find("effects.fgo"),
              std::string::npos);
    EXPECT_NE(refusal(R"({"name": "x", )" + camera + R"(, "parameters": {"effects.fog": 2}})")
                  .find("effects.fog"),
              std::string::npos);

    const Story story = Story::parse(
        R"({"name": "tour", "steps": [{"preset": "a", "hold": 1},
            {"preset": "b", "transition": 2, "easing": "ease-in-out"}]})",
        twoPresets(), s);
    EXPECT_EQ(story.name(), "tour");
    EXPECT_DOUBLE_EQ(story.duration(), 3.0);
    EXPECT_EQ(story.steps()[1].easing, Easing::EaseInOut);

    const auto storyRefusal = [&](const std::string& json) {
        try {
            (void)Story::parse(json, twoPresets(), s, "tour.json");
        } catch (const ConfigError& error) {
            return std::string(error.what());
        }
        return std::string("(accepted)");
    };
    EXPECT_NE(storyRefusal(R"({"steps": []})").find("no steps"), std::string::npos);
    EXPECT_NE(storyRefusal(R"({"steps": [{"preset": "c"}]})").find("no preset \"c\" (known: a, b)"),
              std::string::npos);
    EXPECT_NE(storyRefusal(R"({"steps": [{"preset": "a", "hold": -1}]})").find("steps[0].hold"),
              std::string::npos);
    EXPECT_NE(storyRefusal(R"({"steps": [{"preset": "a", "easing": "bounce"}]})")
                  .find("easing must be linear"),
              std::string::npos);
    EXPECT_NE(storyRefusal(R"([1, 2])").find("tour.json"), std::string::npos);
    for (const char* name : {"3", "\"\"", "null", "[\"tour\"]"}) {
        EXPECT_NE(
            storyRefusal(std::string(R"({"name": )") + name + R"(, "steps": [{"preset": "a"}]})")
                .find("tour.json: \"name\" must be a non-empty string"),
            std::string::npos)
            << name;
    }
}
