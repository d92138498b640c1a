#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/scene/Story.h>

#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <glm/gtc/color_space.hpp>
#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

namespace marion {

using nlohmann::json;

namespace {

[[noreturn]] void fail(const std::string& source, const std::string& why) {
    throw ConfigError(source + ": " + why);
}

json parseJson(std::string_view text, const std::string& source) {
    try {
        return json::parse(text);
    } catch (const json::exception& error) {
        fail(source, std::string("not valid JSON: ") + error.what());
    }
}

glm::vec3 vec3Of(const json& value, const std::string& source, const std::string& what) {
    if (!value.is_array() || value.size() != 3 ||
        !std::all_of(value.begin(), value.end(), [](const json& v) { return v.is_number(); })) {
        fail(source, what + " must be three numbers [x, y, z]");
    }
    return {value[0].get<float>(), value[1].get<float>(), value[2].get<float>()};
}

double numberOf(const json& object, const char* key, double otherwise, const std::string& source,
                const std::string& where) {
    if (!object.contains(key)) {
        return otherwise;
    }
    const json& value = object[key];
    if (!value.is_number() || !std::isfinite(value.get<double>()) || value.get<double>() < 0.0) {
        fail(source, where + "." + key + " must be a number of seconds >= 0, not " + value.dump());
    }
    return value.get<double>();
}

// A camera as a target, a distance and the orientation of its frame (x
// right, y up, z from the target towards the eye).
struct Orbit {
    glm::vec3 target;
    float distance;
    glm::quat orientation;
    float fovDeg;
};

Orbit orbitOf(const Camera& camera) {
    const glm::vec3 toEye = camera.eye - camera.target;
    const float distance = glm::length(toEye);
    const glm::vec3 back = toEye / distance;
    const glm::vec3 right = glm::normalize(glm::cross(camera.up, back));
    const glm::vec3 up = glm::cross(back, right);
    return {camera.target, distance, glm::normalize(glm::quat_cast(glm::mat3(right, up, back))),
            camera.fovDeg};
}

Camera cameraOf(const Orbit& orbit) {
    Camera camera;
    camera.target = orbit.target;
    camera.eye = orbit.target + orbit.orientation * glm::vec3(0.0f, 0.0f, orbit.distance);
    camera.up = glm::normalize(orbit.orientation * glm::vec3(0.0f, 1.0f, 0.0f));
    camera.fovDeg = orbit.fovDeg;
    return camera;
}

const ParameterValue& valueIn(const ViewPreset& preset, const ParameterSpec& spec) {
    const auto it = preset.parameters.find(spec.name);
    return it == preset.parameters.end() ? spec.defaultValue : it->second;
}

} // namespace

// ---- presets ----------------------------------------------------------------

ViewPreset parseViewPreset(std::string_view text, const ParameterSchema& schema,
                           const std::string& source) {
    const json root = parseJson(text, source);
    if (!root.is_object()) {
        fail(source, "a preset is a JSON object {\"name\", \"camera\", \"parameters\"}");
    }
    ViewPreset preset;
    if (!root.contains("name") || !root["name"].is_string() ||
        root["name"].get<std::string>().empty()) {
        fail(source, "\"name\" must be a non-empty string");
    }
    preset.name = root["name"].get<std::string>();
    if (!root.contains("camera") || !root["camera"].is_object()) {
        fail(source, "\"camera\" must be an object {\"eye\", \"target\", \"up\", \"fov_deg\"}");
    }
    const json& camera = root["camera"];
    preset.camera.eye = vec3Of(camera.value("eye", json()), source, "camera.eye");
    preset.camera.target = vec3Of(camera.value("target", json()), source, "camera.target");
    preset.camera.up = camera.contains("up") ? vec3Of(camera["up"], source, "camera.up")
                                             : glm::vec3(0.0f, 0.0f, 1.0f);
    if (camera.contains("fov_deg")) {
        if (!camera["fov_deg"].is_number()) {
            fail(source, "camera.fov_deg must be a number");
        }
        preset.camera.fovDeg = camera["fov_deg"].get<float>();
    }
    try {
        preset.camera.validate();
    } catch (const ConfigError& error) {
        fail(source, std::string("camera: ") + error.what());
    }
    // Checked as a render request's parameters are: a ParameterSet refuses
    // unknown names, other types and values out of range.
    ParameterSet check(std::make_shared<ParameterSchema>(schema));
    const json parameters = root.value("parameters", json::object());
    if (!parameters.is_object()) {
        fail(source, "\"parameters\" must be an object of name: value");
    }
    for (const auto& [name, value] : parameters.items()) {
        try {
            if (value.is_boolean()) {
                check.set(name, value.get<bool>());
            } else if (value.is_number()) {
                check.set(name, value.get<double>());
            } else if (value.is_string()) {
                check.setFromString(name, value.get<std::string>());
            } else if (value.is_array()) {
                check.set(name, vec3Of(value, source, name));
            } else {
                fail(source, "parameter \"" + name +
                                 "\" has a value of no parameter type: " + value.dump());
            }
        } catch (const ConfigError& error) {
            const std::string why = error.what();
            if (why.rfind(source + ": ", 0) == 0) {
                throw;
            }
            fail(source, why);
        }
    }
    for (const ParameterSpec& spec : schema.specs()) {
        if (parameters.contains(spec.name)) {
            const ParameterValue value =
                spec.type == ParameterType::Bool     ? ParameterValue(check.flag(spec.name))
                : spec.type == ParameterType::Colour ? ParameterValue(check.colour(spec.name))
                                                     : ParameterValue(check.number(spec.name));
            preset.parameters.emplace(spec.name, value);
        }
    }
    return preset;
}

ViewPreset readViewPreset(const std::filesystem::path& file, const ParameterSchema& schema) {
    return parseViewPreset(readFileText(file), schema, file.string());
}

// ---- easing -----------------------------------------------------------------

const char* easingName(Easing easing) noexcept {
    switch (easing) {
    case Easing::Linear:
        return "linear";
    case Easing::EaseIn:
        return "ease-in";
    case Easing::EaseOut:
        return "ease-out";
    case Easing::EaseInOut:
        return "ease-in-out";
    case Easing::Step:
        break;
    }
    return "step";
}

double ease(Easing easing, double u) noexcept {
    u = std::clamp(std::isfinite(u) ? u : 0.0, 0.0, 1.0);
    switch (easing) {
    case Easing::Linear:
        return u;
    case Easing::EaseIn:
        return u * u * u;
    case Easing::EaseOut: {
        const double v = 1.0 - u;
        return 1.0 - v * v * v;
    }
    case Easing::EaseInOut: // smootherstep: zero first and second derivative at both ends
        return u * u * u * (u * (u * 6.0 - 15.0) + 10.0);
    case Easing::Step:
        break;
    }
    return u < 1.0 ? 0.0 : 1.0;
}

// ---- stories ----------------------------------------------------------------

Story::Story(std::string name, std::vector<Step> steps, std::vector<ViewPreset> presets,
             std::shared_ptr<const ParameterSchema> schema)
    : mName(std::move(name))
    , mSteps(std::move(steps))
    , mSchema(std::move(schema)) {
    const std::string source = "story \"" + mName + "\"";
    if (mSteps.empty()) {
        fail(source, "has no steps; a story needs at least one preset");
    }
    double t = 0.0;
    for (std::size_t i = 0; i < mSteps.size(); ++i) {
        const Step& step = mSteps[i];
        const std::string where = "step " + std::to_string(i + 1);
        if (!std::isfinite(step.transition) || step.transition < 0.0 || !std::isfinite(step.hold) ||
            step.hold < 0.0) {
            fail(source, where + ": transition and hold must be seconds >= 0");
        }
        const auto preset = std::find_if(presets.begin(), presets.end(), [&](const ViewPreset& p) {
            return p.name == step.preset;
        });
        if (preset == presets.end()) {
            std::string known;
            for (const ViewPreset& p : presets) {
                known += (known.empty() ? "" : ", ") + p.name;
            }
            fail(source, where + ": no preset \"" + step.preset +
                             "\" (known: " + (known.empty() ? "none" : known) + ")");
        }
        mPresets.push_back(*preset);
        mStarts.push_back(t);
        t += (i == 0 ? 0.0 : step.transition) + step.hold;
    }
    mDuration = t;
}

Story Story::parse(std::string_view text, std::vector<ViewPreset> presets,
                   std::shared_ptr<const ParameterSchema> schema, const std::string& source) {
    const json root = parseJson(text, source);
    if (!root.is_object() || !root.contains("steps") || !root["steps"].is_array()) {
        fail(source, "a story is a JSON object {\"name\", \"steps\": [...]}");
    }
    if (root.contains("name") &&
        (!root["name"].is_string() || root["name"].get<std::string>().empty())) {
        fail(source, "\"name\" must be a non-empty string");
    }
    const std::string name = root.value("name", std::string("story"));
    std::vector<Step> steps;
    for (std::size_t i = 0; i < root["steps"].size(); ++i) {
        const json& item = root["steps"][i];
        const std::string where = "steps[" + std::to_string(i) + "]";
        if (!item.is_object() || !item.contains("preset") || !item["preset"].is_string()) {
            fail(source, where + " must be an object with a \"preset\" name");
        }
        Step step;
        step.preset = item["preset"].get<std::string>();
        step.transition = numberOf(item, "transition", 0.0, source, where);
        step.hold = numberOf(item, "hold", 0.0, source, where);
        if (item.contains("easing")) {
            const std::string easing = item["easing"].is_string()
                                           ? item["easing"].get<std::string>()
                                           : item["easing"].dump();
            bool known = false;
            for (const Easing e : {Easing::Linear, Easing::EaseIn, Easing::EaseOut,
                                   Easing::EaseInOut, Easing::Step}) {
                if (easing == easingName(e)) {
                    step.easing = e;
                    known = true;
                }
            }
            if (!known) {
                fail(source, where +
                                 ".easing must be linear, ease-in, ease-out, ease-in-out or "
                                 "step, not \"" +
                                 easing + "\"");
            }
        }
        steps.push_back(std::move(step));
    }
    try {
        return Story(name, std::move(steps), std::move(presets), std::move(schema));
    } catch (const ConfigError& error) {
        fail(source, error.what());
    }
}

StoryFrame Story::at(std::size_t step) const {
    return between(step, step, 1.0);
}

StoryFrame Story::between(std::size_t from, std::size_t to, double u) const {
    const ViewPreset& a = mPresets[from];
    const ViewPreset& b = mPresets[to];
    StoryFrame frame{ParameterSet(mSchema), {}};
    const auto lerp = [u](double x, double y) {
        return x + (y - x) * u;
    };
    for (const ParameterSpec& spec : mSchema->specs()) {
        const ParameterValue& x = valueIn(a, spec);
        const ParameterValue& y = valueIn(b, spec);
        switch (spec.type) {
        case ParameterType::Bool:
            frame.parameters.set(spec.name, u < 0.5 ? std::get<bool>(x) : std::get<bool>(y));
            break;
        case ParameterType::Number:
            frame.parameters.set(
                spec.name,
                std::clamp(lerp(std::get<double>(x), std::get<double>(y)), spec.min, spec.max));
            break;
        case ParameterType::Integer:
            frame.parameters.set(
                spec.name, std::clamp(std::round(lerp(std::get<double>(x), std::get<double>(y))),
                                      spec.min, spec.max));
            break;
        case ParameterType::Colour: {
            // In linear light: half-way between black and white is the grey
            // that emits half the light, not sRGB 0.5.
            const glm::vec3 p = glm::convertSRGBToLinear(std::get<glm::vec3>(x));
            const glm::vec3 q = glm::convertSRGBToLinear(std::get<glm::vec3>(y));
            const glm::vec3 c = glm::clamp(
                glm::convertLinearToSRGB(p + (q - p) * static_cast<float>(u)), 0.0f, 1.0f);
            frame.parameters.set(spec.name, c);
            break;
        }
        }
    }
    // A layer that appears or disappears fades through its opacity: shown
    // for the whole transition, its opacity running from what it had (0 when
    // hidden) to what it will have.
    if (u > 0.0 && u < 1.0) {
        for (const ParameterSpec& spec : mSchema->specs()) {
            constexpr std::string_view suffix = ".visible";
            if (spec.type != ParameterType::Bool || spec.name.size() <= suffix.size() ||
                spec.name.compare(spec.name.size() - suffix.size(), suffix.size(), suffix) != 0) {
                continue;
            }
            const std::string opacityName =
                spec.name.substr(0, spec.name.size() - suffix.size()) + ".opacity";
            const ParameterSpec* opacity = mSchema->find(opacityName);
            const bool shownA = std::get<bool>(valueIn(a, spec));
            const bool shownB = std::get<bool>(valueIn(b, spec));
            if (opacity == nullptr || opacity->type != ParameterType::Number || shownA == shownB) {
                continue;
            }
            const double start = shownA ? std::get<double>(valueIn(a, *opacity)) : 0.0;
            const double end = shownB ? std::get<double>(valueIn(b, *opacity)) : 0.0;
            frame.parameters.set(spec.name, true);
            frame.parameters.set(opacityName,
                                 std::clamp(lerp(start, end), opacity->min, opacity->max));
        }
    }
    // The camera turns along the shorter arc between the two orientations.
    const Orbit p = orbitOf(a.camera);
    const Orbit q = orbitOf(b.camera);
    glm::quat qb = q.orientation;
    if (glm::dot(p.orientation, qb) < 0.0f) {
        qb = -qb;
    }
    const auto f = static_cast<float>(u);
    Orbit orbit{p.target + (q.target - p.target) * f, p.distance + (q.distance - p.distance) * f,
                glm::normalize(glm::slerp(p.orientation, qb, f)),
                p.fovDeg + (q.fovDeg - p.fovDeg) * f};
    frame.camera = u >= 1.0 ? b.camera : u <= 0.0 ? a.camera : cameraOf(orbit);
    return frame;
}

StoryFrame Story::evaluate(double t) const {
    if (!std::isfinite(t)) {
        throw ConfigError("story \"" + mName + "\": t must be a finite number of seconds");
    }
    t = std::clamp(t, 0.0, mDuration);
    // The last step whose transition has begun: at a zero-length transition
    // the later step wins.
    std::size_t step = 0;
    for (std::size_t i = 0; i < mStarts.size(); ++i) {
        if (mStarts[i] <= t) {
            step = i;
        }
    }
    const double transition = step == 0 ? 0.0 : mSteps[step].transition;
    const double into = t - mStarts[step];
    if (step == 0 || into >= transition) {
        return at(step);
    }
    return between(step - 1, step, ease(mSteps[step].easing, into / transition));
}

} // namespace marion
