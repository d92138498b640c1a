#include "PresetAuthoring.h"
#include "Tours.h" // sha256Hex

#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/scene/PresetFolder.h>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <system_error>

namespace marion::server {

using nlohmann::json;

namespace {

EditAnswer answer(int status, std::string_view code, const std::string& message,
                  std::string etag = {}) {
    json body = {{"error", code}, {"message", message}};
    if (!etag.empty()) {
        body["etag"] = etag;
    }
    return {status, body.dump(-1, ' ', false, json::error_handler_t::replace) + "\n",
            std::move(etag), false};
}

// The file a new preset or story of `name` is written to; the two kinds
// have files of their own, so a preset and a story may share a name.
std::string newFileFor(AuthoredKind kind, std::string_view name) {
    return std::string(name) + (kind == AuthoredKind::ViewPreset ? ".view.json" : ".story.json");
}

std::string fileOf(const PresetFolder& folder, AuthoredKind kind, std::string_view name) {
    return kind == AuthoredKind::ViewPreset ? folder.fileOfView(name) : folder.fileOfStory(name);
}

// The file of an existing preset or story of `name`: the one it loaded
// from, else ours when it exists but does not load now (still the one to
// edit); empty when there is none.
// The answer for a `kind` named `name` the folder does not hold.
EditAnswer notFound(AuthoredKind kind, std::string_view name) {
    return answer(404, "not_found",
                  "no " + std::string(toString(kind)) + " \"" + std::string(name) +
                      "\" in the presets folder");
}

std::string existingFileOf(const PresetFolder& folder, AuthoredKind kind, std::string_view name) {
    std::string file = fileOf(folder, kind, name);
    if (file.empty() && folder.errorOf(newFileFor(kind, name)) != nullptr) {
        file = newFileFor(kind, name);
    }
    return file;
}

bool validUtf8(std::string_view text) {
    std::size_t i = 0;
    while (i < text.size()) {
        const auto byte = static_cast<unsigned char>(text[i]);
        std::size_t length = 0;
        std::uint32_t point = 0;
        if (byte < 0x80) {
            length = 1;
            point = byte;
        } else if ((byte & 0xE0) == 0xC0) {
            length = 2;
            point = byte & 0x1F;
        } else if ((byte & 0xF0) == 0xE0) {
            length = 3;
            point = byte & 0x0F;
        } else if ((byte & 0xF8) == 0xF0) {
            length = 4;
            point = byte & 0x07;
        } else {
            return false;
        }
        if (i + length > text.size()) {
            return false;
        }
        for (std::size_t k = 1; k < length; ++k) {
            const auto next = static_cast<unsigned char>(text[i + k]);
            if ((next & 0xC0) != 0x80) {
                return false;
            }
            point = (point << 6) | (next & 0x3F);
        }
        // Overlong forms, surrogates and points past Unicode are not UTF-8.
        static constexpr std::uint32_t SMALLEST[] = {0, 0, 0x80, 0x800, 0x10000};
        if (point < SMALLEST[length] || point > 0x10FFFF || (point >= 0xD800 && point <= 0xDFFF)) {
            return false;
        }
        i += length;
    }
    return true;
}

// The file's bytes, or empty when there is no such file; throws IoError when
// it exists but cannot be read.
std::optional<std::string> currentBytes(const std::filesystem::path& path) {
    std::error_code error;
    if (!std::filesystem::is_regular_file(path, error)) {
        return std::nullopt;
    }
    return readFileText(path);
}

// The ETags of an If-Match or If-None-Match header: "*" or a list of quoted
// tags, weak ones (W/"...") compared by their tag as RFC 9110 §13.1.1 says
// for If-None-Match; If-Match compares strongly, and Marion sends only
// strong tags, so a weak one there never matches.
bool conditionMatches(std::string_view header, const std::string& etag, bool strong) {
    std::size_t i = 0;
    while (i < header.size()) {
        while (i < header.size() && (header[i] == ' ' || header[i] == '\t' || header[i] == ',')) {
            ++i;
        }
        if (i >= header.size()) {
            break;
        }
        if (header[i] == '*') {
            return true;
        }
        bool weak = false;
        if (header.compare(i, 2, "W/") == 0) {
            weak = true;
            i += 2;
        }
        const std::size_t end = header.find('"', i + 1);
        if (i >= header.size() || header[i] != '"' || end == std::string_view::npos) {
            return false; // malformed: matches nothing
        }
        if (header.substr(i, end + 1 - i) == etag && !(weak && strong)) {
            return true;
        }
        i = end + 1;
    }
    return false;
}

// The precondition of a write or removal of a file whose bytes now are
// `current` (none: no file): empty when it may go ahead, else the answer.
std::optional<EditAnswer> refusePrecondition(const EditConditions& conditions,
                                             const std::optional<std::string>& current,
                                             const std::string& what, bool creating) {
    const std::string etag = current ? PresetAuthoring::etagOf(*current) : std::string();
    if (conditions.ifMatch) {
        if (!current) {
            return answer(412, "precondition_failed",
                          what + " does not exist (any more): If-Match names a version of it");
        }
        if (!conditionMatches(*conditions.ifMatch, etag, true)) {
            return answer(412, "precondition_failed",
                          what + " changed since that version was read (If-Match " +
                              *conditions.ifMatch + ", now " + etag +
                              "): read it again and apply the change to what is there",
                          etag);
        }
        return std::nullopt;
    }
    if (conditions.ifNoneMatch) {
        if (current && conditionMatches(*conditions.ifNoneMatch, etag, false)) {
            return answer(412, "precondition_failed",
                          what + " already exists (If-None-Match " + *conditions.ifNoneMatch + ")",
                          etag);
        }
        return std::nullopt;
    }
    if (current) {
        return answer(428, "precondition_required",
                      what + " exists: send If-Match with the ETag of the version you edited "
                             "(from GET), or If-Match: * to overwrite whatever is there",
                      etag);
    }
    if (!creating) {
        return answer(404, "not_found", what + " does not exist");
    }
    return std::nullopt;
}

} // namespace

std::string_view toString(AuthoredKind kind) noexcept {
    return kind == AuthoredKind::ViewPreset ? "view preset" : "story";
}

std::string PresetAuthoring::whyNotAName(std::string_view name) {
    if (name.empty()) {
        return "a name must not be empty";
    }
    if (name.size() > MAX_NAME_BYTES) {
        return "a name has at most " + std::to_string(MAX_NAME_BYTES) + " bytes of UTF-8, not " +
               std::to_string(name.size());
    }
    if (!validUtf8(name)) {
        return "a name must be UTF-8";
    }
    if (name.front() == '.') {
        return "a name must not start with a dot";
    }
    for (const char c : name) {
        if (c == '/' || c == '\\') {
            return "a name must not hold a path separator ('/' or '\\')";
        }
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7F) {
            return "a name must not hold control characters";
        }
    }
    return {};
}

std::string PresetAuthoring::etagOf(std::string_view bytes) {
    return "\"" + sha256Hex(bytes).substr(0, 32) + "\"";
}

EditAnswer PresetAuthoring::list(AuthoredKind kind,
                                 const std::shared_ptr<const ParameterSchema>& schema) const {
    const std::lock_guard lock(mMutex);
    const PresetFolder folder = PresetFolder::read(mFolder, schema);
    json items = json::array();
    const auto add = [&](const std::string& name) {
        const std::string file = fileOf(folder, kind, name);
        json item = {{"name", name}, {"file", file}, {"etag", nullptr}};
        try {
            if (const auto bytes = currentBytes(mFolder / file)) {
                item["etag"] = etagOf(*bytes);
            }
        } catch (const IoError&) {
            // Gone or unreadable since the folder was read: no version.
        }
        items.push_back(std::move(item));
    };
    if (kind == AuthoredKind::ViewPreset) {
        for (const ViewPreset& view : folder.views()) {
            add(view.name);
        }
    } else {
        for (const Story& story : folder.stories()) {
            add(story.name());
        }
    }
    const json body = {{kind == AuthoredKind::ViewPreset ? "view_presets" : "stories", items}};
    return {200, body.dump(-1, ' ', false, json::error_handler_t::replace) + "\n", {}, false};
}

EditAnswer PresetAuthoring::get(AuthoredKind kind, std::string_view name,
                                const std::shared_ptr<const ParameterSchema>& schema) const {
    if (const std::string why = whyNotAName(name); !why.empty()) {
        return answer(400, "bad_name", why);
    }
    const std::lock_guard lock(mMutex);
    const PresetFolder folder = PresetFolder::read(mFolder, schema);
    const std::string file = existingFileOf(folder, kind, name);
    if (file.empty()) {
        return notFound(kind, name);
    }
    const std::optional<std::string> bytes = currentBytes(mFolder / file);
    if (!bytes) {
        return answer(404, "not_found", file + " is gone from the presets folder");
    }
    return {200, *bytes, etagOf(*bytes), false};
}

EditAnswer PresetAuthoring::put(AuthoredKind kind, std::string_view name, std::string_view body,
                                const EditConditions& conditions,
                                const std::shared_ptr<const ParameterSchema>& schema) {
    const std::string kindName(toString(kind));
    if (const std::string why = whyNotAName(name); !why.empty()) {
        return answer(400, "bad_name", why);
    }
    if (body.size() > MAX_BODY_BYTES) {
        return answer(413, "too_large",
                      "a " + kindName + " has at most " + std::to_string(MAX_BODY_BYTES) +
                          " bytes, not " + std::to_string(body.size()));
    }
    json document;
    try {
        document = json::parse(body);
    } catch (const json::exception& error) {
        return answer(400, "bad_body", "the body is not valid JSON: " + std::string(error.what()));
    }
    if (!document.is_object()) {
        return answer(400, "bad_body", "the body must be a JSON object");
    }
    if (kind == AuthoredKind::ViewPreset &&
        (!document.contains("camera") || document.contains("steps"))) {
        return answer(400, "bad_body",
                      R"(a view preset has a "camera" and no "steps" (docs/stories.md))");
    }
    if (kind == AuthoredKind::Story && !document.contains("steps")) {
        return answer(400, "bad_body", R"(a story has "steps" (docs/stories.md))");
    }
    if (!document.contains("name")) {
        document["name"] = std::string(name);
    } else if (!document["name"].is_string() || document["name"].get<std::string>() != name) {
        return answer(400, "bad_body",
                      "the body's \"name\" is " + document["name"].dump() + ", the path's \"" +
                          std::string(name) + "\": leave it out or make them one");
    }
    const std::string text = document.dump(2, ' ', false, json::error_handler_t::strict) + "\n";

    const std::lock_guard lock(mMutex);
    const PresetFolder folder = PresetFolder::read(mFolder, schema);
    std::string file = fileOf(folder, kind, name);
    if (file.empty()) {
        file = newFileFor(kind, name);
        // A hand-named file may hold another name under ours.
        const bool taken =
            folder.storyOfFile(file) != nullptr ||
            std::any_of(folder.views().begin(), folder.views().end(), [&](const ViewPreset& view) {
                return folder.fileOfView(view.name) == file;
            });
        if (taken) {
            return answer(409, "conflict",
                          file + " holds a preset or story of another name: rename that file");
        }
    }
    const std::string what = kindName + " \"" + std::string(name) + "\" (" + file + ")";
    const std::optional<std::string> current = currentBytes(mFolder / file);
    if (auto refusal = refusePrecondition(conditions, current, what, true)) {
        return std::move(*refusal);
    }
    if (!current) {
        std::size_t files = 0;
        std::error_code error;
        for (std::filesystem::directory_iterator it(mFolder, error), end; !error && it != end;
             it.increment(error)) {
            if (it->path().extension() == ".json") {
                ++files;
            }
        }
        if (files >= MAX_FILES) {
            return answer(507, "too_many",
                          "the presets folder holds " + std::to_string(files) +
                              " files, the most it takes: delete some first");
        }
    }
    const PresetFolder after = PresetFolder::preview(mFolder, schema, {file, text});
    if (const PresetFolder::FileError* error = after.errorOf(file)) {
        return answer(400, "bad_body", error->error);
    }
    try {
        writeFileAtomically(
            mFolder / file,
            std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()));
    } catch (const IoError& error) {
        spdlog::error("authoring: {}", error.what());
        if (error.outOfSpace()) {
            return answer(507, "no_space",
                          std::string(error.what()) + "; " + what + " is as it was");
        }
        return answer(500, "write_failed",
                      std::string(error.what()) + "; " + what + " is as it was");
    }
    spdlog::info("authoring: {} {}", current ? "updated" : "created", what);
    json result = {
        {"name", std::string(name)}, {"file", file}, {"etag", etagOf(text)}, {"created", !current}};
    return {current ? 200 : 201, result.dump(-1, ' ', false, json::error_handler_t::replace) + "\n",
            etagOf(text), true};
}

EditAnswer PresetAuthoring::remove(AuthoredKind kind, std::string_view name,
                                   const EditConditions& conditions,
                                   const std::shared_ptr<const ParameterSchema>& schema) {
    const std::string kindName(toString(kind));
    if (const std::string why = whyNotAName(name); !why.empty()) {
        return answer(400, "bad_name", why);
    }
    const std::lock_guard lock(mMutex);
    const PresetFolder folder = PresetFolder::read(mFolder, schema);
    const std::string file = existingFileOf(folder, kind, name);
    if (file.empty()) {
        return notFound(kind, name);
    }
    const std::string what = kindName + " \"" + std::string(name) + "\" (" + file + ")";
    const std::optional<std::string> current = currentBytes(mFolder / file);
    if (auto refusal = refusePrecondition(conditions, current, what, false)) {
        return std::move(*refusal);
    }
    if (kind == AuthoredKind::ViewPreset) {
        // The stories that would no longer load without it.
        const PresetFolder after = PresetFolder::preview(mFolder, schema, {file, std::nullopt});
        std::string users;
        for (const Story& story : folder.stories()) {
            if (after.story(story.name()) == nullptr) {
                users += (users.empty() ? "\"" : ", \"") + story.name() + "\"";
            }
        }
        if (!users.empty()) {
            return answer(409, "in_use",
                          what + " is timed by the story(ies) " + users +
                              ": take it out of them first");
        }
    }
    std::error_code error;
    std::filesystem::remove(mFolder / file, error);
    if (error) {
        return answer(500, "write_failed", "cannot delete " + file + ": " + error.message());
    }
    spdlog::info("authoring: deleted {}", what);
    return {204, {}, {}, true};
}

} // namespace marion::server
