#pragma once
// The studio's edits of the presets folder (docs/stories.md, "Authoring"):
// GET, PUT and DELETE of one view preset or story by name. A write is
// checked against every rule the folder's reader applies (PresetFolder::
// preview: the schema, names other files hold, the presets a story times)
// before anything is written; it is written atomically (a temporary file
// renamed over the old, so the presets watcher never reads half a file);
// and each file's version is an ETag of its bytes, so that two illustrators
// editing one story get 412 instead of losing each other's work. One edit
// at a time; the caller reads the folder again after a change.

#include <marion/scene/Parameters.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

namespace marion::server {

enum class AuthoredKind : std::uint8_t { ViewPreset, Story };

// "view preset" or "story", for messages.
[[nodiscard]] std::string_view toString(AuthoredKind kind) noexcept;

// The conditional headers of a request, as sent.
struct EditConditions {
    std::optional<std::string> ifMatch;
    std::optional<std::string> ifNoneMatch;
};

// An HTTP answer: status, JSON body, and the ETag of the file when there is
// one (after a write: the new one; on 412: the current one).
struct EditAnswer {
    int status = 200;
    std::string body;
    std::string etag;
    // Whether the folder changed (it must be read again and clients told).
    bool changed = false;
};

class PresetAuthoring {
public:
    static constexpr std::size_t MAX_NAME_BYTES = 100;
    static constexpr std::size_t MAX_BODY_BYTES = 64 * 1024;
    static constexpr std::size_t MAX_FILES = 1000;

    explicit PresetAuthoring(std::filesystem::path folder)
        : mFolder(std::move(folder)) {}

    // Why `name` cannot be a preset or story name that files are made
    // from, or empty: UTF-8 of 1 to MAX_NAME_BYTES bytes, no path separator
    // or control character, not starting with a dot.
    [[nodiscard]] static std::string whyNotAName(std::string_view name);
    // The ETag of a file of these bytes: a quoted hash of them.
    [[nodiscard]] static std::string etagOf(std::string_view bytes);

    // {"view_presets" | "stories": [{"name", "file", "etag"}]} in file-name order.
    [[nodiscard]] EditAnswer list(AuthoredKind kind,
                                  const std::shared_ptr<const ParameterSchema>& schema) const;
    // The file's JSON as it is on disk, with its ETag.
    [[nodiscard]] EditAnswer get(AuthoredKind kind, std::string_view name,
                                 const std::shared_ptr<const ParameterSchema>& schema) const;
    // Creates (If-None-Match: *, or nothing) or replaces (If-Match: its
    // ETag, or *) the preset or story `name` with `body`.
    [[nodiscard]] EditAnswer put(AuthoredKind kind, std::string_view name, std::string_view body,
                                 const EditConditions& conditions,
                                 const std::shared_ptr<const ParameterSchema>& schema);
    // Deletes it (If-Match: its ETag, or *); refused while a story times it.
    [[nodiscard]] EditAnswer remove(AuthoredKind kind, std::string_view name,
                                    const EditConditions& conditions,
                                    const std::shared_ptr<const ParameterSchema>& schema);

private:
    std::filesystem::path mFolder;
    mutable std::mutex mMutex; // one edit at a time: check, write, rename
};

} // namespace marion::server
