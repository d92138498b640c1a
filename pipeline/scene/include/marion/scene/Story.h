#pragma once
// Presets and stories (paper §5.4.1): an illustrator stores parameter
// settings and a camera as a named view preset, and times presets with a
// story script; every parameter and the camera are interpolated into an
// animation. Evaluation is a pure function of the time, so the server, an
// offline render and a test all see the same frame at the same t.
//
//   preset:  {"name": "nucleus", "camera": {"eye": [..], "target": [..],
//             "up": [..], "fov_deg": 40}, "parameters": {"membrane.opacity": 0.2}}
//   story:   {"name": "tour", "steps": [
//               {"preset": "overview", "hold": 1.0},
//               {"preset": "nucleus", "transition": 2.0, "easing": "ease-in-out",
//                "hold": 1.5}]}
//
// Between two steps numbers interpolate (integers rounded), colours in linear
// light, a layer that appears or disappears fades through its opacity instead
// of popping, other switches flip half-way, and the camera turns by slerp of
// its orientation while its distance, target and field of view interpolate.

#include <marion/core/Export.h>
#include <marion/render/Camera.h>
#include <marion/scene/Parameters.h>

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace marion {

// A named parameter set and camera. Parameters it does not name keep the
// schema's default.
struct ViewPreset {
    using Parameters = std::map<std::string, ParameterValue, std::less<>>;
    std::string name;
    Camera camera;
    Parameters parameters;
};

// Parses a preset from JSON and checks every parameter against `schema`
// (names, types, ranges) and the camera. Throws ConfigError naming `source`
// (a file name, or "preset") and what is wrong.
[[nodiscard]] MARION_EXPORT ViewPreset parseViewPreset(std::string_view json,
                                                       const ParameterSchema& schema,
                                                       const std::string& source = "preset");
// The same for a file; IoError when it cannot be read.
[[nodiscard]] MARION_EXPORT ViewPreset readViewPreset(const std::filesystem::path& file,
                                                      const ParameterSchema& schema);

enum class Easing : std::uint8_t { Linear, EaseIn, EaseOut, EaseInOut, Step };

// "linear", "ease-in", "ease-out", "ease-in-out", "step".
[[nodiscard]] MARION_EXPORT const char* easingName(Easing easing) noexcept;
// The eased fraction of `u` in [0, 1]: 0 at 0, 1 at 1, monotonic.
[[nodiscard]] MARION_EXPORT double ease(Easing easing, double u) noexcept;

// One frame of a story: the parameters and the camera at a time.
struct StoryFrame {
    ParameterSet parameters;
    Camera camera;
};

class MARION_EXPORT Story {
public:
    struct Step {
        std::string preset;
        double transition = 0.0; // seconds from the step before (ignored on the first)
        Easing easing = Easing::EaseInOut;
        double hold = 0.0; // seconds the preset is held after the transition
    };

    // A story of `steps` over `presets` (by name), checked: at least one
    // step, every preset known, durations finite and >= 0. Throws ConfigError.
    Story(std::string name, std::vector<Step> steps, std::vector<ViewPreset> presets,
          std::shared_ptr<const ParameterSchema> schema);

    // Parses {"name", "steps": [{"preset", "transition", "easing", "hold"}]}
    // ("name" defaults to "story"). Throws ConfigError naming `source`.
    [[nodiscard]] static Story parse(std::string_view json, std::vector<ViewPreset> presets,
                                     std::shared_ptr<const ParameterSchema> schema,
                                     const std::string& source = "story");

    [[nodiscard]] const std::string& name() const noexcept { return mName; }
    [[nodiscard]] const std::vector<Step>& steps() const noexcept { return mSteps; }
    // The sum of every transition after the first step and every hold.
    [[nodiscard]] double duration() const noexcept { return mDuration; }

    // The frame at time `t` in seconds, clamped to [0, duration()]. At a
    // zero-length transition the later step wins. Throws ConfigError for a
    // t that is not finite.
    [[nodiscard]] StoryFrame evaluate(double t) const;

private:
    [[nodiscard]] StoryFrame at(std::size_t step) const;
    [[nodiscard]] StoryFrame between(std::size_t from, std::size_t to, double u) const;

    std::string mName;
    std::vector<Step> mSteps;
    std::vector<ViewPreset> mPresets; // one per step, in step order
    std::vector<double> mStarts;      // when each step's transition starts
    std::shared_ptr<const ParameterSchema> mSchema;
    double mDuration = 0.0;
};

} // namespace marion
