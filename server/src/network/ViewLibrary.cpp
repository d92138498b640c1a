#include "ViewLibrary.h"

#include <marion/core/Error.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

namespace marion::server {

using nlohmann::json;

namespace {

json cameraOf(const Camera& camera) {
    return json::parse(cameraJson(camera));
}

json valueOf(const ParameterValue& value) {
    if (const bool* flag = std::get_if<bool>(&value)) {
        return *flag;
    }
    if (const double* number = std::get_if<double>(&value)) {
        return *number;
    }
    const glm::vec3& c = std::get<glm::vec3>(value);
    return json::array({c.r, c.g, c.b});
}

// Every value of `set`, by name: a story frame as render parameters.
std::vector<std::pair<std::string, ParameterValue>> valuesOf(const ParameterSet& set) {
    std::vector<std::pair<std::string, ParameterValue>> values;
    values.reserve(set.schema().specs().size());
    for (const ParameterSpec& spec : set.schema().specs()) {
        switch (spec.type) {
        case ParameterType::Bool:
            values.emplace_back(spec.name, set.flag(spec.name));
            break;
        case ParameterType::Colour:
            values.emplace_back(spec.name, set.colour(spec.name));
            break;
        case ParameterType::Number:
        case ParameterType::Integer:
            values.emplace_back(spec.name, set.number(spec.name));
            break;
        }
    }
    return values;
}

// The render's own params after the preset's: the later wins.
void applyOnTop(RenderMessage& message, std::vector<std::pair<std::string, ParameterValue>> base,
                const Camera& camera) {
    for (auto& own : message.params) {
        base.push_back(std::move(own));
    }
    message.params = std::move(base);
    if (!message.camera) {
        message.camera = camera;
    }
}

std::string namesOf(const std::vector<std::string>& names) {
    if (names.empty()) {
        return "none";
    }
    std::string list;
    for (const std::string& name : names) {
        list += (list.empty() ? "\"" : ", \"") + name + "\"";
    }
    return list;
}

} // namespace

std::shared_ptr<const ViewLibrary>
ViewLibrary::load(const std::filesystem::path& folder,
                  const std::shared_ptr<const ParameterSchema>& schema,
                  const ViewLibrary* previous) {
    return std::shared_ptr<const ViewLibrary>(new ViewLibrary(
        PresetFolder::read(folder, schema, previous != nullptr ? &previous->mFolder : nullptr),
        schema));
}

Story ViewLibrary::draft(std::string_view text) const {
    return Story::parse(text, mFolder.views(), mSchema, "render.story");
}

ViewLibrary::ViewLibrary(PresetFolder folder, std::shared_ptr<const ParameterSchema> schema)
    : mFolder(std::move(folder))
    , mSchema(std::move(schema)) {
    json views = json::array();
    for (const ViewPreset& preset : mFolder.views()) {
        json parameters = json::object();
        for (const auto& [name, value] : preset.parameters) {
            parameters[name] = valueOf(value);
        }
        views.push_back({{"name", preset.name},
                         {"camera", cameraOf(preset.camera)},
                         {"parameters", parameters}});
    }
    for (const Story& story : mFolder.stories()) {
        mStoryNames.push_back(story.name());
    }
    std::sort(mStoryNames.begin(), mStoryNames.end());
    json stories = json::array();
    for (const std::string& name : mStoryNames) {
        const Story& story = *mFolder.story(name);
        json steps = json::array();
        for (const Story::Step& step : story.steps()) {
            steps.push_back({{"preset", step.preset},
                             {"transition", step.transition},
                             {"easing", easingName(step.easing)},
                             {"hold", step.hold}});
        }
        stories.push_back({{"name", name}, {"duration", story.duration()}, {"steps", steps}});
    }
    mJson = json{{"view_presets", views}, {"stories", stories}}.dump(
        -1, ' ', false, json::error_handler_t::replace);
}

std::optional<ProtocolError> ViewLibrary::resolve(RenderMessage& message) const {
    if (message.view) {
        const ViewPreset* preset = view(*message.view);
        if (preset == nullptr) {
            std::vector<std::string> names;
            for (const ViewPreset& p : mFolder.views()) {
                names.push_back(p.name);
            }
            return ProtocolError{message.id, ErrorCode::UnknownView,
                                 "render.view: no view preset \"" + *message.view +
                                     "\" (known: " + namesOf(names) + ")"};
        }
        std::vector<std::pair<std::string, ParameterValue>> base(preset->parameters.begin(),
                                                                 preset->parameters.end());
        applyOnTop(message, std::move(base), preset->camera);
    }
    std::optional<Story> drafted;
    if (message.storyDraft) {
        try {
            drafted = draft(*message.storyDraft);
        } catch (const ConfigError& error) {
            // Which preset is unknown, which field is malformed, in the
            // words the presets folder uses.
            const bool unknownPreset =
                std::string_view(error.what()).find("no preset \"") != std::string_view::npos;
            return ProtocolError{message.id,
                                 unknownPreset ? ErrorCode::UnknownView : ErrorCode::OutOfRange,
                                 error.what()};
        }
    }
    if (message.story || drafted) {
        const Story* found = drafted ? &*drafted : story(*message.story);
        if (found == nullptr) {
            return ProtocolError{message.id, ErrorCode::UnknownView,
                                 "render.story: no story \"" + *message.story +
                                     "\" (known: " + namesOf(mStoryNames) + ")"};
        }
        const double t = message.t.value_or(0.0);
        // A client stepping at 1/fps may land a rounding error past the end.
        constexpr double SLACK = 1e-6;
        if (!(t >= -SLACK && t <= found->duration() + SLACK)) {
            char text[64];
            std::snprintf(text, sizeof text, "%g", found->duration());
            return ProtocolError{message.id, ErrorCode::OutOfRange,
                                 "render.t must be 0.." + std::string(text) +
                                     " s (the length of \"" + found->name() + "\"), not " +
                                     std::to_string(t)};
        }
        StoryFrame frame = found->evaluate(t);
        applyOnTop(message, valuesOf(frame.parameters), frame.camera);
    }
    return std::nullopt;
}

std::optional<ProtocolError> resolveView(RenderMessage& message, const ViewLibrary* library) {
    if (!message.view && !message.story && !message.storyDraft) {
        return std::nullopt;
    }
    if (library == nullptr) {
        return ProtocolError{message.id, ErrorCode::UnknownView,
                             std::string("render.") + (message.view ? "view" : "story") +
                                 ": this server has no presets folder (--presets)"};
    }
    return library->resolve(message);
}

} // namespace marion::server
