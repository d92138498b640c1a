#include "ViewLibrary.h"

#include <marion/core/Error.h>
#include <marion/core/FileIo.h>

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
    auto library = std::make_shared<ViewLibrary>();
    std::vector<std::filesystem::path> files;
    std::error_code error;
    for (const auto& entry : std::filesystem::directory_iterator(folder, error)) {
        if (entry.path().extension() == ".json" && entry.is_regular_file(error)) {
            files.push_back(entry.path());
        }
    }
    if (error) {
        library->mErrors.push_back(
            {folder.string(), "cannot list the presets folder: " + error.message()});
        files.clear();
    }
    std::sort(files.begin(), files.end());

    // The text of every file: this version, else the last one that loaded.
    struct Source {
        std::string file;
        std::string text;
        bool story = false;
    };
    std::vector<Source> sources;
    const auto fallBack = [&](const std::string& file, const std::string& why) {
        const std::string kept = previous != nullptr && previous->mGoodText.contains(file)
                                     ? " (its last good version serves on)"
                                     : "";
        library->mErrors.push_back({file, why + kept});
        if (!kept.empty()) {
            return std::optional<std::string>(previous->mGoodText.at(file));
        }
        return std::optional<std::string>();
    };
    for (const std::filesystem::path& path : files) {
        const std::string file = path.filename().string();
        std::optional<std::string> text;
        try {
            text = readFileText(path);
            const json parsed = json::parse(*text);
            if (!parsed.is_object()) {
                throw ConfigError(file + ": a preset or story is a JSON object");
            }
            sources.push_back({file, *text, parsed.contains("steps")});
        } catch (const json::exception& e) {
            if (auto kept = fallBack(file, file + ": not valid JSON: " + e.what())) {
                sources.push_back({file, *kept, json::parse(*kept).contains("steps")});
            }
        } catch (const std::exception& e) {
            if (auto kept = fallBack(file, e.what())) {
                sources.push_back({file, *kept, json::parse(*kept).contains("steps")});
            }
        }
    }

    // Presets first: stories refer to them by name.
    const auto parsePreset = [&](const Source& source) {
        ViewPreset preset = parseViewPreset(source.text, *schema, source.file);
        if (std::any_of(library->mViews.begin(), library->mViews.end(),
                        [&](const ViewPreset& p) { return p.name == preset.name; })) {
            throw ConfigError(source.file + ": another file already names a preset \"" +
                              preset.name + "\"");
        }
        return preset;
    };
    for (const Source& source : sources) {
        if (source.story) {
            continue;
        }
        try {
            library->mViews.push_back(parsePreset(source));
            library->mGoodText[source.file] = source.text;
        } catch (const std::exception& e) {
            if (auto kept = fallBack(source.file, e.what()); kept && *kept != source.text) {
                try {
                    library->mViews.push_back(parsePreset({source.file, *kept, false}));
                    library->mGoodText[source.file] = *kept;
                } catch (const std::exception&) {
                    // The old version does not fit the new schema either.
                }
            }
        }
    }
    for (const Source& source : sources) {
        if (!source.story) {
            continue;
        }
        const auto parseStory = [&](const std::string& text) {
            Story story = Story::parse(text, library->mViews, schema, source.file);
            if (library->mStories.contains(story.name())) {
                throw ConfigError(source.file + ": another file already names a story \"" +
                                  story.name() + "\"");
            }
            const std::string name = story.name();
            library->mStories.emplace(name, std::move(story));
        };
        try {
            parseStory(source.text);
            library->mGoodText[source.file] = source.text;
        } catch (const std::exception& e) {
            if (auto kept = fallBack(source.file, e.what()); kept && *kept != source.text) {
                try {
                    parseStory(*kept);
                    library->mGoodText[source.file] = *kept;
                } catch (const std::exception&) {
                }
            }
        }
    }

    json views = json::array();
    for (const ViewPreset& preset : library->mViews) {
        json parameters = json::object();
        for (const auto& [name, value] : preset.parameters) {
            parameters[name] = valueOf(value);
        }
        views.push_back({{"name", preset.name},
                         {"camera", cameraOf(preset.camera)},
                         {"parameters", parameters}});
    }
    json stories = json::array();
    for (const auto& [name, story] : library->mStories) {
        json steps = json::array();
        for (const Story::Step& step : story.steps()) {
            steps.push_back({{"preset", step.preset},
                             {"transition", step.transition},
                             {"easing", easingName(step.easing)},
                             {"hold", step.hold}});
        }
        stories.push_back({{"name", name}, {"duration", story.duration()}, {"steps", steps}});
    }
    library->mJson = json{{"view_presets", views}, {"stories", stories}}.dump(
        -1, ' ', false, json::error_handler_t::replace);
    return library;
}

const ViewPreset* ViewLibrary::view(std::string_view name) const {
    const auto it = std::find_if(mViews.begin(), mViews.end(),
                                 [&](const ViewPreset& p) { return p.name == name; });
    return it == mViews.end() ? nullptr : &*it;
}

const Story* ViewLibrary::story(std::string_view name) const {
    const auto it = mStories.find(name);
    return it == mStories.end() ? nullptr : &it->second;
}

std::optional<ProtocolError> ViewLibrary::resolve(RenderMessage& message) const {
    if (message.view) {
        const ViewPreset* preset = view(*message.view);
        if (preset == nullptr) {
            std::vector<std::string> names;
            for (const ViewPreset& p : mViews) {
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
    if (message.story) {
        const Story* found = story(*message.story);
        if (found == nullptr) {
            std::vector<std::string> names;
            for (const auto& [name, s] : mStories) {
                names.push_back(name);
            }
            return ProtocolError{message.id, ErrorCode::UnknownView,
                                 "render.story: no story \"" + *message.story +
                                     "\" (known: " + namesOf(names) + ")"};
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
    if (!message.view && !message.story) {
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
