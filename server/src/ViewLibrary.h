#pragma once
// The server's presets folder (paper §5.4.1): view presets and the stories
// that time them, one JSON file each (docs/stories.md; a file with "steps"
// is a story). Loaded against the scene's parameter schema and replaced as a
// whole when a file changes; a file that no longer parses keeps its last
// good version serving and says why in /api/status. Clients see the list in
// the welcome and render a preset or a story frame by name.

#include "Protocol.h"

#include <marion/scene/Story.h>

#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace marion::server {

class ViewLibrary {
public:
    struct FileError {
        std::string file;
        std::string error;
    };

    // Every *.json in `folder` over `schema`; `previous` supplies the last
    // good text of a file that fails now. A folder that cannot be listed is
    // an error of its own; the library is then empty (or the previous one's).
    [[nodiscard]] static std::shared_ptr<const ViewLibrary>
    load(const std::filesystem::path& folder, const std::shared_ptr<const ParameterSchema>& schema,
         const ViewLibrary* previous);

    [[nodiscard]] const ViewPreset* view(std::string_view name) const;
    [[nodiscard]] const Story* story(std::string_view name) const;
    [[nodiscard]] const std::vector<FileError>& errors() const noexcept { return mErrors; }
    [[nodiscard]] std::size_t viewCount() const noexcept { return mViews.size(); }
    [[nodiscard]] std::size_t storyCount() const noexcept { return mStories.size(); }

    // What clients see: {"view_presets": [{"name", "camera", "parameters"}],
    // "stories": [{"name", "duration", "steps": [{"preset", "transition",
    // "easing", "hold"}]}]}.
    [[nodiscard]] const std::string& listJson() const noexcept { return mJson; }

    // Resolves a render that names a view preset or a story frame: its
    // camera and every parameter first, then the render's own camera and
    // params on top. An unknown name or a t outside the story is an error.
    [[nodiscard]] std::optional<ProtocolError> resolve(RenderMessage& message) const;

private:
    std::vector<ViewPreset> mViews;
    std::map<std::string, Story, std::less<>> mStories;
    std::vector<FileError> mErrors;
    std::map<std::string, std::string> mGoodText; // file name -> last text that loaded
    std::string mJson;
};

// Resolves `message` against `library` (null: no presets folder).
[[nodiscard]] std::optional<ProtocolError> resolveView(RenderMessage& message,
                                                       const ViewLibrary* library);

} // namespace marion::server
