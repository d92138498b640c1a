#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/scene/PresetFolder.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>
#include <exception>
#include <optional>
#include <system_error>

namespace marion {

namespace {

enum class PresetFileKind : std::uint8_t { ViewPreset, Story };

// One version of a file's text and what it holds; `kind` is empty when it
// is neither, and `why` then says so.
struct PresetText {
    std::string text;
    std::optional<PresetFileKind> kind;
    std::string why;
};

// The folder's one rule for telling presets and stories apart.
PresetText classifyPresetText(const std::string& file, std::string text) {
    nlohmann::json root;
    try {
        root = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& error) {
        return {std::move(text), std::nullopt, file + ": not valid JSON: " + error.what()};
    }
    if (!root.is_object()) {
        return {std::move(text), std::nullopt, file + ": a preset or story is a JSON object"};
    }
    if (root.contains("steps")) {
        return {std::move(text), PresetFileKind::Story, {}};
    }
    if (root.contains("camera")) {
        return {std::move(text), PresetFileKind::ViewPreset, {}};
    }
    return {std::move(text), std::nullopt,
            file + R"(: neither a view preset (it has no "camera") nor a story (no "steps"))"};
}

// A file on its way through read(): its text now and, with a previous
// read, the text that loaded then (when it differs).
struct PendingPresetFile {
    std::string name;
    std::optional<PresetText> current; // empty: unreadable
    std::optional<PresetText> kept;
    bool failed = false; // the current text did not load
    std::string why;     // and why
    bool loaded = false;
    bool fromKept = false;
};

// The *.json regular files directly in `folder`, sorted; `error` set when it
// cannot be listed.
std::vector<std::filesystem::path> presetFilesIn(const std::filesystem::path& folder,
                                                 std::error_code& error) {
    std::vector<std::filesystem::path> files;
    std::filesystem::directory_iterator it(folder, error);
    for (; !error && it != std::filesystem::directory_iterator(); it.increment(error)) {
        std::error_code ignored; // a file that vanished meanwhile is not one
        if (it->path().extension() == ".json" && it->is_regular_file(ignored)) {
            files.push_back(it->path());
        }
    }
    if (error) {
        files.clear();
    }
    std::sort(files.begin(), files.end());
    return files;
}

} // namespace

PresetFolder PresetFolder::read(const std::filesystem::path& folder,
                                const std::shared_ptr<const ParameterSchema>& schema,
                                const PresetFolder* previous) {
    return readWith(folder, schema, previous, nullptr);
}

PresetFolder PresetFolder::preview(const std::filesystem::path& folder,
                                   const std::shared_ptr<const ParameterSchema>& schema,
                                   const FileChange& change) {
    return readWith(folder, schema, nullptr, &change);
}

PresetFolder PresetFolder::readWith(const std::filesystem::path& folder,
                                    const std::shared_ptr<const ParameterSchema>& schema,
                                    const PresetFolder* previous, const FileChange* change) {
    PresetFolder result;
    result.mFolder = folder;
    std::error_code listError;
    std::vector<std::filesystem::path> paths = presetFilesIn(folder, listError);
    if (listError) {
        result.mErrors.push_back(
            {folder.string(), "cannot list the presets folder: " + listError.message()});
        return result;
    }
    if (change != nullptr) {
        const std::filesystem::path changed = folder / change->file;
        std::erase(paths, changed);
        if (change->text) {
            paths.insert(std::upper_bound(paths.begin(), paths.end(), changed), changed);
        }
    }

    std::vector<PendingPresetFile> files;
    files.reserve(paths.size());
    for (const std::filesystem::path& path : paths) {
        PendingPresetFile& file = files.emplace_back();
        file.name = path.filename().string();
        try {
            const bool changed = change != nullptr && change->file == file.name;
            file.current =
                classifyPresetText(file.name, changed ? *change->text : readFileText(path));
            file.failed = !file.current->kind;
            file.why = file.current->why;
        } catch (const std::exception& error) {
            file.failed = true;
            file.why = error.what();
        }
        if (previous != nullptr) {
            const auto good = previous->mLoadedText.find(file.name);
            if (good != previous->mLoadedText.end() &&
                (!file.current || file.current->text != good->second)) {
                file.kept = classifyPresetText(file.name, good->second);
            }
        }
    }

    // Which file holds each name, for the message about a second one.
    std::map<std::string, std::string, std::less<>> viewFiles;
    std::map<std::string, std::string, std::less<>> storyFiles;
    const auto addView = [&](const PendingPresetFile& file, const std::string& text) {
        ViewPreset preset = parseViewPreset(text, *schema, file.name);
        if (const auto other = viewFiles.find(preset.name); other != viewFiles.end()) {
            throw ConfigError(file.name + ": " + other->second + " already names a view preset \"" +
                              preset.name + "\"");
        }
        viewFiles.emplace(preset.name, file.name);
        result.mViews.push_back(std::move(preset));
        result.mViewFiles.push_back(file.name);
        result.mLoadedText[file.name] = text;
    };
    const auto addStory = [&](const PendingPresetFile& file, const std::string& text) {
        Story story = Story::parse(text, result.mViews, schema, file.name);
        if (const auto other = storyFiles.find(story.name()); other != storyFiles.end()) {
            throw ConfigError(file.name + ": " + other->second + " already names a story \"" +
                              story.name() + "\"");
        }
        storyFiles.emplace(story.name(), file.name);
        result.mStories.push_back(std::move(story));
        result.mStoryFiles.push_back(file.name);
        result.mLoadedText[file.name] = text;
    };
    // Loads `file` as `kind`: its text now, else (once that has failed, as
    // either kind) its kept version. Any exception a parser throws is the
    // file's error, so one bad file never stops a reload.
    const auto load = [](PendingPresetFile& file, PresetFileKind kind, const auto& add) {
        if (file.loaded) {
            return;
        }
        if (file.current && file.current->kind == kind) {
            try {
                add(file, file.current->text);
                file.loaded = true;
                return;
            } catch (const std::exception& error) {
                file.failed = true;
                file.why = error.what();
            }
        }
        if (file.failed && file.kept && file.kept->kind == kind) {
            try {
                add(file, file.kept->text);
                file.loaded = true;
                file.fromKept = true;
            } catch (const std::exception&) {
                // The old version does not fit the schema or the folder now
                // either: the file's own error stands.
            }
        }
    };
    for (PendingPresetFile& file : files) {
        load(file, PresetFileKind::ViewPreset, addView);
    }
    for (PendingPresetFile& file : files) {
        load(file, PresetFileKind::Story, addStory);
    }
    for (const PendingPresetFile& file : files) {
        if (file.failed) {
            result.mErrors.push_back(
                {file.name,
                 file.why + (file.fromKept ? " (its last good version serves on)" : "")});
        }
    }
    return result;
}

const ViewPreset* PresetFolder::view(std::string_view name) const {
    const auto it = std::find_if(mViews.begin(), mViews.end(),
                                 [&](const ViewPreset& preset) { return preset.name == name; });
    return it == mViews.end() ? nullptr : &*it;
}

const Story* PresetFolder::story(std::string_view name) const {
    const auto it = std::find_if(mStories.begin(), mStories.end(),
                                 [&](const Story& story) { return story.name() == name; });
    return it == mStories.end() ? nullptr : &*it;
}

const Story* PresetFolder::storyOfFile(std::string_view file) const {
    const auto it = std::find(mStoryFiles.begin(), mStoryFiles.end(), file);
    return it == mStoryFiles.end() ? nullptr
                                   : &mStories[static_cast<std::size_t>(it - mStoryFiles.begin())];
}

std::string PresetFolder::fileOfView(std::string_view name) const {
    const ViewPreset* preset = view(name);
    return preset == nullptr ? std::string()
                             : mViewFiles[static_cast<std::size_t>(preset - mViews.data())];
}

std::string PresetFolder::fileOfStory(std::string_view name) const {
    const Story* found = story(name);
    return found == nullptr ? std::string()
                            : mStoryFiles[static_cast<std::size_t>(found - mStories.data())];
}

const PresetFolder::FileError* PresetFolder::errorOf(std::string_view file) const {
    const auto it = std::find_if(mErrors.begin(), mErrors.end(),
                                 [&](const FileError& error) { return error.file == file; });
    return it == mErrors.end() ? nullptr : &*it;
}

void PresetFolder::throwOnErrors() const {
    if (mErrors.empty()) {
        return;
    }
    std::string message = "the presets folder " + mFolder.string() + " does not load: ";
    if (mErrors.size() == 1) {
        message += mErrors.front().error;
    } else {
        message += std::to_string(mErrors.size()) + " files have errors:";
        for (const FileError& error : mErrors) {
            message += "\n  " + error.error;
        }
    }
    throw ConfigError(message);
}

} // namespace marion
