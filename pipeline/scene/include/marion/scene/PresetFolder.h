#pragma once
// A presets folder (paper §5.4.1, docs/stories.md): one JSON file per view
// preset or story, read by every host (marion-server's library, marion-render
// --story) with one rule. Every regular file named *.json directly in the
// folder is read, in file-name order; a JSON object with "steps" is a story,
// any other object with a "camera" a view preset, and anything else an error
// of that file. The presets are read first, then the stories over them, so a
// story names presets of the same folder; names are unique among the presets
// and among the stories (the first file in name order keeps a name).

#include <marion/core/Export.h>
#include <marion/scene/Story.h>

#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace marion {

class MARION_EXPORT PresetFolder {
public:
    // A file that did not load, or the folder when it cannot be listed.
    struct FileError {
        std::string file;  // the file's name in the folder, or the folder's path
        std::string error; // a sentence for a person: "FILE: why"
    };

    // Reads `folder` against `schema`. A bad file is left out and named in
    // errors(); with `previous` (the folder read before, for hot reload) the
    // last version of that file which loaded there serves on instead, and
    // its error says so. Throws nothing for bad files or a folder that
    // cannot be listed (then the result is empty but for the error).
    [[nodiscard]] static PresetFolder read(const std::filesystem::path& folder,
                                           const std::shared_ptr<const ParameterSchema>& schema,
                                           const PresetFolder* previous = nullptr);

    // A file written or removed, for preview().
    struct FileChange {
        std::string file;                // a file name directly in the folder
        std::optional<std::string> text; // its new text; empty: it is removed
    };

    // The folder as read() would read it after `change`, which is not made:
    // how an editor checks a write against every rule of the folder (the
    // schema, names taken by other files, presets a story needs) before it
    // writes. No previous read: a file that fails is an error here.
    [[nodiscard]] static PresetFolder preview(const std::filesystem::path& folder,
                                              const std::shared_ptr<const ParameterSchema>& schema,
                                              const FileChange& change);

    // The folder as given to read().
    [[nodiscard]] const std::filesystem::path& folder() const noexcept { return mFolder; }
    // The view presets, in file-name order.
    [[nodiscard]] const std::vector<ViewPreset>& views() const noexcept { return mViews; }
    // The stories, in file-name order.
    [[nodiscard]] const std::vector<Story>& stories() const noexcept { return mStories; }
    // The view preset or story of that name, or null.
    [[nodiscard]] const ViewPreset* view(std::string_view name) const;
    [[nodiscard]] const Story* story(std::string_view name) const;
    // The story read from the file of that name in the folder, or null.
    [[nodiscard]] const Story* storyOfFile(std::string_view file) const;
    // The file the view preset or story of that name loaded from; empty
    // when none did.
    [[nodiscard]] std::string fileOfView(std::string_view name) const;
    [[nodiscard]] std::string fileOfStory(std::string_view name) const;
    // The error of that file, or null when it loaded.
    [[nodiscard]] const FileError* errorOf(std::string_view file) const;
    // Every file that did not load as it is now, in file-name order.
    [[nodiscard]] const std::vector<FileError>& errors() const noexcept { return mErrors; }

    // Throws ConfigError naming the folder and every error, when there is
    // one: for a host that refuses a folder with a bad file.
    void throwOnErrors() const;

private:
    PresetFolder() = default;
    [[nodiscard]] static PresetFolder readWith(const std::filesystem::path& folder,
                                               const std::shared_ptr<const ParameterSchema>& schema,
                                               const PresetFolder* previous,
                                               const FileChange* change);

    std::filesystem::path mFolder;
    std::vector<ViewPreset> mViews;
    std::vector<Story> mStories;
    std::vector<std::string> mViewFiles;  // the file of each view preset
    std::vector<std::string> mStoryFiles; // the file of each story
    std::vector<FileError> mErrors;
    // The text each file loaded from (its last good version, for the next
    // read), by file name.
    std::map<std::string, std::string, std::less<>> mLoadedText;
};

} // namespace marion
