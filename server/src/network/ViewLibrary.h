#pragma once
// The server's presets folder (paper §5.4.1): view presets and the stories
// that time them, one JSON file each, read by PresetFolder (docs/stories.md).
// Loaded against the scene's parameter schema and replaced as a whole when a
// file changes; a file that no longer parses keeps its last good version
// serving and says why in /api/status. Clients see the list in the welcome
// and render a preset or a story frame by name.

#include "Protocol.h"

#include <marion/scene/PresetFolder.h>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace marion::server {

class ViewLibrary {
public:
    using FileError = PresetFolder::FileError;

    // Every preset and story in `folder` over `schema` (PresetFolder::read);
    // `previous` supplies the last good text of a file that fails now. A
    // folder that cannot be listed is an error of its own; the library is
    // then empty.
    [[nodiscard]] static std::shared_ptr<const ViewLibrary>
    load(const std::filesystem::path& folder, const std::shared_ptr<const ParameterSchema>& schema,
         const ViewLibrary* previous);

    [[nodiscard]] const ViewPreset* view(std::string_view name) const { return mFolder.view(name); }
    [[nodiscard]] const Story* story(std::string_view name) const { return mFolder.story(name); }
    // A story that is not in the folder (the studio's draft, JSON text) over
    // the folder's presets; throws ConfigError naming what is wrong.
    [[nodiscard]] Story draft(std::string_view text) const;
    [[nodiscard]] const std::vector<FileError>& errors() const noexcept { return mFolder.errors(); }
    [[nodiscard]] std::size_t viewCount() const noexcept { return mFolder.views().size(); }
    [[nodiscard]] std::size_t storyCount() const noexcept { return mFolder.stories().size(); }

    // What clients see: {"view_presets": [{"name", "camera", "parameters"}],
    // "stories": [{"name", "duration", "steps": [{"preset", "transition",
    // "easing", "hold"}]}]}.
    [[nodiscard]] const std::string& listJson() const noexcept { return mJson; }

    // Resolves a render that names a view preset or a story frame: its
    // camera and every parameter first, then the render's own camera and
    // params on top. An unknown name or a t outside the story is an error.
    [[nodiscard]] std::optional<ProtocolError> resolve(RenderMessage& message) const;

private:
    ViewLibrary(PresetFolder folder, std::shared_ptr<const ParameterSchema> schema);

    PresetFolder mFolder;
    std::shared_ptr<const ParameterSchema> mSchema; // the folder was read against
    std::vector<std::string> mStoryNames;           // sorted: the order clients see them in
    std::string mJson;
};

// Resolves `message` against `library` (null: no presets folder).
[[nodiscard]] std::optional<ProtocolError> resolveView(RenderMessage& message,
                                                       const ViewLibrary* library);

} // namespace marion::server
