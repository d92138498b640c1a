#include "Protocol.h"

#include <marion/core/Error.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>

namespace marion::server {

using nlohmann::json;

namespace {

// Deeper nesting than any valid message needs; refused while parsing so a
// hostile "[[[[...]]]]" costs nothing.
constexpr int MAX_JSON_DEPTH = 32;
// Ids are echoed back to JavaScript clients: integers a double holds exactly.
constexpr std::uint64_t MAX_ID = (std::uint64_t{1} << 53) - 1;
constexpr std::size_t MAX_CODECS = 8;

struct TooDeep {};

// What went wrong while reading one field: carries its code.
struct FieldError {
    ErrorCode code;
    std::string message;
};

const char* jsonTypeName(const json& value) {
    if (value.is_number()) {
        return "a number";
    }
    if (value.is_boolean()) {
        return "a boolean";
    }
    if (value.is_string()) {
        return "a string";
    }
    if (value.is_array()) {
        return "an array";
    }
    if (value.is_object()) {
        return "an object";
    }
    return "null";
}

// At most `limit` characters of `text` for quoting in a message.
std::string quote(std::string_view text, std::size_t limit = 64) {
    if (text.size() <= limit) {
        return std::string(text);
    }
    return std::string(text.substr(0, limit)) + "...";
}

std::string shortDump(const json& value) {
    return quote(value.dump(-1, ' ', false, json::error_handler_t::replace));
}

// An integral JSON number as int64, or a FieldError.
std::int64_t integral(const json& value, const std::string& field) {
    if (!value.is_number()) {
        throw FieldError{ErrorCode::BadType,
                         field + " must be an integer, not " + jsonTypeName(value)};
    }
    if (value.is_number_unsigned()) {
        const auto v = value.get<std::uint64_t>();
        return v > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())
                   ? std::numeric_limits<std::int64_t>::max()
                   : static_cast<std::int64_t>(v);
    }
    if (value.is_number_integer()) {
        return value.get<std::int64_t>();
    }
    const double v = value.get<double>();
    if (!std::isfinite(v) || std::floor(v) != v) {
        throw FieldError{ErrorCode::OutOfRange,
                         field + " must be an integer, not " + shortDump(value)};
    }
    // Integral but huge (1e300): saturated, so the range check names it.
    if (v >= 9.0e18) {
        return std::numeric_limits<std::int64_t>::max();
    }
    if (v <= -9.0e18) {
        return std::numeric_limits<std::int64_t>::min();
    }
    return static_cast<std::int64_t>(v);
}

double number(const json& value, const std::string& field) {
    if (!value.is_number()) {
        throw FieldError{ErrorCode::BadType,
                         field + " must be a number, not " + jsonTypeName(value)};
    }
    const double v = value.get<double>();
    if (!std::isfinite(v)) {
        throw FieldError{ErrorCode::OutOfRange, field + " must be finite"};
    }
    return v;
}

glm::vec3 vec3(const json& value, const std::string& field) {
    if (!value.is_array() || value.size() != 3) {
        throw FieldError{ErrorCode::BadType,
                         field + " must be an array of 3 numbers, not " + shortDump(value)};
    }
    glm::vec3 v;
    for (int i = 0; i < 3; ++i) {
        const double c =
            number(value[static_cast<std::size_t>(i)], field + "[" + std::to_string(i) + "]");
        if (std::fabs(c) > 1.0e30) {
            throw FieldError{ErrorCode::OutOfRange,
                             field + "[" + std::to_string(i) + "] is out of range"};
        }
        v[i] = static_cast<float>(c);
    }
    return v;
}

int size(const json& message, const char* name, int cap) {
    const std::string field = std::string("render.") + name;
    const auto it = message.find(name);
    if (it == message.end()) {
        throw FieldError{ErrorCode::MissingField, field + " is required"};
    }
    const std::int64_t v = integral(*it, field);
    if (v < 1) {
        throw FieldError{ErrorCode::OutOfRange, field + " must be 1.." + std::to_string(cap) +
                                                    ", not " + std::to_string(v)};
    }
    if (v > cap) {
        throw FieldError{ErrorCode::TooLarge, field + " " + std::to_string(v) +
                                                  " is above this server's cap of " +
                                                  std::to_string(cap)};
    }
    return static_cast<int>(v);
}

Camera camera(const json& value) {
    if (!value.is_object()) {
        throw FieldError{ErrorCode::BadType, std::string("render.camera must be an object, not ") +
                                                 jsonTypeName(value)};
    }
    Camera camera;
    camera.up = {0.0f, 0.0f, 1.0f};
    for (const char* required : {"eye", "target"}) {
        if (!value.contains(required)) {
            throw FieldError{ErrorCode::MissingField,
                             std::string("render.camera.") + required + " is required"};
        }
    }
    camera.eye = vec3(value["eye"], "render.camera.eye");
    camera.target = vec3(value["target"], "render.camera.target");
    if (const auto up = value.find("up"); up != value.end()) {
        camera.up = vec3(*up, "render.camera.up");
    }
    if (const auto fov = value.find("fov_deg"); fov != value.end()) {
        camera.fovDeg = static_cast<float>(number(*fov, "render.camera.fov_deg"));
    }
    try {
        camera.validate();
    } catch (const ConfigError& error) {
        throw FieldError{ErrorCode::OutOfRange, std::string("render.camera: ") + error.what()};
    }
    return camera;
}

ParameterValue parameterValue(const ParameterSpec& spec, const json& value) {
    const std::string field = "render.params[\"" + spec.name + "\"]";
    const std::string expected = std::string(" must be ") + parameterTypeName(spec.type);
    switch (spec.type) {
    case ParameterType::Bool:
        if (!value.is_boolean()) {
            throw FieldError{ErrorCode::BadType, field + expected + ", not " + jsonTypeName(value)};
        }
        return value.get<bool>();
    case ParameterType::Integer:
        return static_cast<double>(integral(value, field));
    case ParameterType::Number:
        return number(value, field);
    case ParameterType::Colour:
        // "#rrggbb" strings are parsed by the caller through the schema.
        return vec3(value, field);
    }
    return 0.0;
}

std::vector<std::pair<std::string, ParameterValue>>
parameters(const json& value, const std::shared_ptr<const ParameterSchema>& schema) {
    if (!value.is_object()) {
        throw FieldError{ErrorCode::BadType, std::string("render.params must be an object, not ") +
                                                 jsonTypeName(value)};
    }
    std::vector<std::pair<std::string, ParameterValue>> result;
    ParameterSet scratch(schema); // checks ranges with the schema's own messages
    for (const auto& [name, raw] : value.items()) {
        const ParameterSpec* spec = schema->find(name);
        if (spec == nullptr) {
            try {
                scratch.set(name, false);
            } catch (const ConfigError& error) {
                throw FieldError{ErrorCode::UnknownParameter, error.what()};
            }
            throw FieldError{ErrorCode::UnknownParameter,
                             "unknown parameter \"" + quote(name) + "\""};
        }
        try {
            if (spec->type == ParameterType::Colour && raw.is_string()) {
                scratch.setFromString(name, raw.get<std::string>());
                result.emplace_back(name, scratch.colour(name));
                continue;
            }
            ParameterValue v = parameterValue(*spec, raw);
            scratch.set(name, v);
            result.emplace_back(name, std::move(v));
        } catch (const ConfigError& error) {
            throw FieldError{ErrorCode::OutOfRange, error.what()};
        }
    }
    return result;
}

RenderMessage render(const json& message, const std::shared_ptr<const ParameterSchema>& schema,
                     const ProtocolLimits& limits) {
    RenderMessage render;
    render.width = size(message, "width", limits.maxWidth);
    render.height = size(message, "height", limits.maxHeight);
    if (std::int64_t{render.width} * render.height > limits.maxPixels) {
        throw FieldError{ErrorCode::TooLarge,
                         "render.width x render.height is " +
                             std::to_string(std::int64_t{render.width} * render.height) +
                             " pixels, over this server's " + std::to_string(limits.maxPixels) +
                             " (the welcome's limits.max_pixels)"};
    }
    if (const auto it = message.find("quality"); it != message.end()) {
        const std::int64_t quality = integral(*it, "render.quality");
        if (quality < 1 || quality > 100) {
            throw FieldError{ErrorCode::OutOfRange,
                             "render.quality must be 1..100, not " + std::to_string(quality)};
        }
        render.quality = static_cast<int>(quality);
    }
    if (const auto it = message.find("preset"); it != message.end()) {
        if (!it->is_string()) {
            throw FieldError{ErrorCode::BadType,
                             std::string("render.preset must be a string, not ") +
                                 jsonTypeName(*it)};
        }
        try {
            render.preset = parseQualityPreset(it->get<std::string>());
        } catch (const ConfigError& error) {
            throw FieldError{ErrorCode::OutOfRange, std::string("render.preset: ") + error.what()};
        }
    }
    if (const auto it = message.find("camera"); it != message.end()) {
        render.camera = camera(*it);
    }
    if (const auto it = message.find("params"); it != message.end()) {
        render.params = parameters(*it, schema);
    }
    const auto name = [&](const char* field) -> std::optional<std::string> {
        const auto it = message.find(field);
        if (it == message.end()) {
            return std::nullopt;
        }
        if (!it->is_string() || it->get_ref<const std::string&>().empty()) {
            throw FieldError{ErrorCode::BadType, std::string("render.") + field +
                                                     " must be a name (a non-empty string), not " +
                                                     shortDump(*it)};
        }
        return it->get<std::string>();
    };
    render.view = name("view");
    if (const auto it = message.find("story"); it != message.end() && it->is_object()) {
        // A draft: checked against the presets when it is resolved.
        render.storyDraft = it->dump();
    } else {
        render.story = name("story");
    }
    if (const auto it = message.find("codec"); it != message.end()) {
        if (!it->is_string()) {
            throw FieldError{ErrorCode::BadType,
                             std::string("render.codec must be a string, not ") +
                                 jsonTypeName(*it)};
        }
        render.codec = parseFrameCodec(it->get_ref<const std::string&>());
        if (!render.codec) {
            throw FieldError{ErrorCode::OutOfRange,
                             "render.codec must be \"jpeg\" or \"h264\", not " + shortDump(*it)};
        }
    }
    if (const auto it = message.find("keyframe"); it != message.end()) {
        if (!it->is_boolean()) {
            throw FieldError{ErrorCode::BadType,
                             std::string("render.keyframe must be true or false, not ") +
                                 jsonTypeName(*it)};
        }
        render.keyframe = it->get<bool>();
    }
    const bool anyStory = render.story || render.storyDraft;
    if (render.view && anyStory) {
        throw FieldError{ErrorCode::OutOfRange,
                         "render.view and render.story exclude each other: name one"};
    }
    if (const auto it = message.find("t"); it != message.end()) {
        if (!anyStory) {
            throw FieldError{ErrorCode::MissingField, "render.t is a time in render.story, "
                                                      "which is missing"};
        }
        render.t = number(*it, "render.t");
    } else if (anyStory) {
        throw FieldError{ErrorCode::MissingField,
                         "render.t (seconds into the story) is required with render.story"};
    }
    return render;
}

ClientMessage hello(const json& message) {
    HelloMessage hello;
    const auto codecs = message.find("codecs");
    if (codecs == message.end()) {
        return hello;
    }
    if (!codecs->is_array() || codecs->size() > MAX_CODECS) {
        return ProtocolError{std::nullopt, ErrorCode::BadType,
                             "hello.codecs must be an array of at most " +
                                 std::to_string(MAX_CODECS) +
                                 " codec names in order of preference, such as [\"h264\", "
                                 "\"jpeg\"], not " +
                                 shortDump(*codecs)};
    }
    hello.codecs.emplace();
    for (const json& codec : *codecs) {
        if (!codec.is_string() || codec.get_ref<const std::string&>().empty() ||
            codec.get_ref<const std::string&>().size() > 32) {
            return ProtocolError{std::nullopt, ErrorCode::BadType,
                                 "hello.codecs holds names (strings of 1 to 32 characters), not " +
                                     shortDump(codec)};
        }
        hello.codecs->push_back(codec.get<std::string>());
    }
    return hello;
}

ClientMessage tour(const json& message) {
    const auto action = message.find("action");
    if (action == message.end()) {
        return ProtocolError{std::nullopt, ErrorCode::MissingField,
                             "tour.action is required (\"start\", \"join\" or \"leave\")"};
    }
    if (!action->is_string()) {
        return ProtocolError{std::nullopt, ErrorCode::BadType,
                             std::string("tour.action must be a string, not ") +
                                 jsonTypeName(*action)};
    }
    const std::string& verb = action->get_ref<const std::string&>();
    TourMessage tour;
    if (verb == "start") {
        tour.action = TourMessage::Action::Start;
        if (const auto key = message.find("key"); key != message.end()) {
            if (!key->is_string()) {
                return ProtocolError{std::nullopt, ErrorCode::BadType,
                                     std::string("tour.key must be a string, not ") +
                                         jsonTypeName(*key)};
            }
            tour.key = key->get<std::string>();
            const bool ok =
                tour.key.size() >= 32 && tour.key.size() <= 128 &&
                std::all_of(tour.key.begin(), tour.key.end(), [](char c) {
                    return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '-' || c == '_';
                });
            if (!ok) {
                return ProtocolError{std::nullopt, ErrorCode::OutOfRange,
                                     "tour.key must be 32 to 128 characters, letters, digits, "
                                     "'-' or '_' (the web client sends 32 random hex digits)"};
            }
        }
    } else if (verb == "leave") {
        tour.action = TourMessage::Action::Leave;
    } else if (verb == "join") {
        tour.action = TourMessage::Action::Join;
        const auto id = message.find("tour");
        if (id == message.end()) {
            return ProtocolError{std::nullopt, ErrorCode::MissingField,
                                 "tour.tour (the id the presenter got) is required to join"};
        }
        if (!id->is_string()) {
            return ProtocolError{std::nullopt, ErrorCode::BadType,
                                 std::string("tour.tour must be a string, not ") +
                                     jsonTypeName(*id)};
        }
        tour.tour = id->get<std::string>();
        if (const auto keyframe = message.find("keyframe"); keyframe != message.end()) {
            if (!keyframe->is_boolean()) {
                return ProtocolError{std::nullopt, ErrorCode::BadType,
                                     std::string("tour.keyframe must be a boolean, not ") +
                                         jsonTypeName(*keyframe)};
            }
            tour.keyframe = keyframe->get<bool>();
        }
    } else {
        return ProtocolError{std::nullopt, ErrorCode::OutOfRange,
                             "tour.action must be \"start\", \"join\" or \"leave\", not \"" +
                                 quote(verb) + "\""};
    }
    return tour;
}

} // namespace

const char* errorCodeName(ErrorCode code) noexcept {
    switch (code) {
    case ErrorCode::BadJson:
        return "bad_json";
    case ErrorCode::BadType:
        return "bad_type";
    case ErrorCode::MissingField:
        return "missing_field";
    case ErrorCode::OutOfRange:
        return "out_of_range";
    case ErrorCode::TooLarge:
        return "too_large";
    case ErrorCode::UnknownParameter:
        return "unknown_parameter";
    case ErrorCode::RateLimited:
        return "rate_limited";
    case ErrorCode::Overloaded:
        return "overloaded";
    case ErrorCode::NotReady:
        return "not_ready";
    case ErrorCode::ShuttingDown:
        return "shutting_down";
    case ErrorCode::Internal:
        return "internal";
    case ErrorCode::UnknownView:
        return "unknown_view";
    case ErrorCode::UnknownTour:
        return "unknown_tour";
    case ErrorCode::InTour:
        return "in_tour";
    case ErrorCode::TourTaken:
        return "tour_taken";
    case ErrorCode::BadKey:
        return "bad_key";
    }
    return "internal";
}

ClientMessage parseClientMessage(std::string_view text,
                                 const std::shared_ptr<const ParameterSchema>& schema,
                                 const ProtocolLimits& limits) {
    json message;
    try {
        message = json::parse(text, [](int depth, json::parse_event_t, json&) {
            // depth 0 is the message itself: 32 levels in all.
            if (depth >= MAX_JSON_DEPTH) {
                throw TooDeep{};
            }
            return true;
        });
    } catch (const TooDeep&) {
        return ProtocolError{std::nullopt, ErrorCode::BadJson,
                             "the message nests deeper than " + std::to_string(MAX_JSON_DEPTH) +
                                 " levels"};
    } catch (const json::exception& error) {
        // parse_error (including NaN and Infinity, which JSON has not) and
        // out_of_range (a number that overflows a double).
        return ProtocolError{std::nullopt, ErrorCode::BadJson,
                             std::string("the message is not valid JSON: ") + error.what()};
    }
    if (!message.is_object()) {
        return ProtocolError{std::nullopt, ErrorCode::BadType,
                             std::string("a message must be a JSON object, not ") +
                                 jsonTypeName(message)};
    }
    const auto type = message.find("type");
    if (type == message.end()) {
        return ProtocolError{std::nullopt, ErrorCode::MissingField,
                             "the message has no \"type\" (\"hello\" or \"render\")"};
    }
    if (!type->is_string()) {
        return ProtocolError{std::nullopt, ErrorCode::BadType,
                             std::string("\"type\" must be a string, not ") + jsonTypeName(*type)};
    }
    const std::string& name = type->get_ref<const std::string&>();
    if (name == "hello") {
        return hello(message);
    }
    if (name == "tour") {
        return tour(message);
    }
    if (name != "render") {
        return ProtocolError{std::nullopt, ErrorCode::BadType,
                             "unknown message type \"" + quote(name) +
                                 "\" (known: \"hello\", \"render\", \"tour\")"};
    }

    std::optional<std::uint64_t> id;
    try {
        const auto it = message.find("id");
        if (it == message.end()) {
            throw FieldError{ErrorCode::MissingField, "render.id is required"};
        }
        const std::int64_t v = integral(*it, "render.id");
        if (v < 0 || static_cast<std::uint64_t>(v) > MAX_ID) {
            throw FieldError{ErrorCode::OutOfRange,
                             "render.id must be 0..2^53-1, not " + shortDump(*it)};
        }
        id = static_cast<std::uint64_t>(v);
        RenderMessage result = render(message, schema, limits);
        result.id = *id;
        return result;
    } catch (const FieldError& error) {
        return ProtocolError{id, error.code, error.message};
    }
}

std::string errorJson(const ProtocolError& error) {
    json message = {{"type", "error"},
                    {"id", nullptr},
                    {"code", errorCodeName(error.code)},
                    {"message", error.message}};
    if (error.id) {
        message["id"] = *error.id;
    }
    return message.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string droppedJson(std::uint64_t id, std::uint64_t replacedBy) {
    return json{{"type", "dropped"}, {"id", id}, {"replaced_by", replacedBy}}.dump();
}

const char* frameCodecName(FrameCodec codec) noexcept {
    return codec == FrameCodec::H264 ? "h264" : "jpeg";
}

std::optional<FrameCodec> parseFrameCodec(std::string_view name) noexcept {
    if (name == "jpeg") {
        return FrameCodec::Jpeg;
    }
    if (name == "h264") {
        return FrameCodec::H264;
    }
    return std::nullopt;
}

CodecChoice chooseCodec(const HelloMessage& hello, bool h264) {
    CodecChoice choice;
    if (!hello.codecs) {
        return choice;
    }
    const std::string sent = h264 ? "jpeg, h264" : "jpeg";
    bool chosen = false;
    for (const std::string& name : *hello.codecs) {
        const std::optional<FrameCodec> codec = parseFrameCodec(name);
        if (!codec) {
            choice.warnings.push_back("codec \"" + quote(name) +
                                      "\" is not one this server sends (it sends " + sent + ")");
            continue;
        }
        if (*codec == FrameCodec::H264 && !h264) {
            choice.warnings.push_back(
                "h264 is off on this server (--h264-encoder off, or no H.264 encoder opened)");
            continue;
        }
        if (!chosen) {
            choice.codec = *codec;
            chosen = true;
        }
    }
    if (!chosen) {
        choice.warnings.push_back("none of hello.codecs is sent here: frames come as jpeg");
    }
    return choice;
}

const char* frameSourceName(FrameSource source) noexcept {
    switch (source) {
    case FrameSource::Uncached:
        return nullptr;
    case FrameSource::Miss:
        return "miss";
    case FrameSource::Hit:
        return "hit";
    case FrameSource::Shared:
        return "shared";
    case FrameSource::Reprojected:
        return "reprojected";
    }
    return nullptr;
}

std::string frameJson(const FrameInfo& frame) {
    // Times rounded to microseconds: enough for any client, short on the wire.
    const auto ms = [](double v) {
        return std::round(v * 1000.0) / 1000.0;
    };
    json out = {{"type", "frame"},
                {"id", frame.id},
                {"width", frame.width},
                {"height", frame.height},
                {"worker", frame.worker},
                {"device", frame.device},
                {"queue_ms", ms(frame.queueMs)},
                {"render_ms", ms(frame.renderMs)},
                {"encode_ms", ms(frame.encodeMs)},
                {"bytes", frame.bytes},
                {"codec", frameCodecName(frame.codec)},
                {"keyframe", frame.keyframe}};
    if (frame.estimateMs && std::isfinite(*frame.estimateMs)) {
        out["estimate_ms"] = ms(std::max(0.0, *frame.estimateMs));
    }
    if (const char* source = frameSourceName(frame.cache)) {
        out["cache"] = source;
    }
    if (frame.preset) {
        out["quality"] = qualityPresetName(*frame.preset);
    }
    if (frame.reprojectDegrees) {
        out["reproject_deg"] = ms(*frame.reprojectDegrees);
    }
    if (frame.reprojectDolly) {
        out["reproject_dolly"] = ms(*frame.reprojectDolly);
    }
    if (!frame.tour.empty()) {
        out["tour"] = frame.tour;
    }
    return out.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string cameraJson(const Camera& camera) {
    return json{{"eye", {camera.eye.x, camera.eye.y, camera.eye.z}},
                {"target", {camera.target.x, camera.target.y, camera.target.z}},
                {"up", {camera.up.x, camera.up.y, camera.up.z}},
                {"fov_deg", camera.fovDeg}}
        .dump();
}

} // namespace marion::server
