#pragma once
// Protocol version 1 (docs/protocol.md): client messages parsed and checked
// into typed messages, server messages written as JSON text. Every way a
// message can be wrong maps to one error code and a message that says what
// and why; nothing here touches the network or GL.

#include <marion/render/Camera.h>
#include <marion/scene/Parameters.h>
#include <marion/scene/QualityPreset.h>

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

namespace marion::server {

inline constexpr int PROTOCOL_VERSION = 1;

enum class ErrorCode : std::uint8_t {
    BadJson,
    BadType,
    MissingField,
    OutOfRange,
    TooLarge,
    UnknownParameter,
    RateLimited,
    Overloaded,
    NotReady,
    ShuttingDown,
    Internal,
    UnknownView, // a view preset or story the presets folder has not
    UnknownTour, // a tour id nobody presents
    InTour,      // a tour viewer asked for its own render
    TourTaken,   // start with an id another connection presents
    BadKey,      // start with a key that is not the URL's tour's, or none
};
inline constexpr std::size_t ERROR_CODE_COUNT = 16;

// The snake_case name clients see, e.g. "bad_json".
[[nodiscard]] const char* errorCodeName(ErrorCode code) noexcept;

struct ProtocolError {
    std::optional<std::uint64_t> id; // the render's id when it could be read
    ErrorCode code = ErrorCode::Internal;
    std::string message;
};

struct ProtocolLimits {
    int maxWidth = 4096;
    int maxHeight = 4096;
    std::int64_t maxPixels = 4096LL * 4096; // width x height of one frame
};

// How a frame's picture is coded (docs/protocol.md, "Codecs"): a JPEG, or
// one H.264 access unit of the connection's stream.
enum class FrameCodec : std::uint8_t { Jpeg, H264 };
// "jpeg", "h264".
[[nodiscard]] const char* frameCodecName(FrameCodec codec) noexcept;
[[nodiscard]] std::optional<FrameCodec> parseFrameCodec(std::string_view name) noexcept;

// {"type":"hello","codecs":[...]}: the codecs the client decodes, in its
// order of preference (absent: JPEG). Names are kept as sent, known or not:
// the welcome says which were not.
struct HelloMessage {
    std::optional<std::vector<std::string>> codecs;
};

// The codec a connection's frames come in: the first of the hello's codecs
// this server sends (`h264`: whether it sends H.264), JPEG when none is,
// and a warning for each name it does not send, for the welcome.
struct CodecChoice {
    FrameCodec codec = FrameCodec::Jpeg;
    std::vector<std::string> warnings;
};
[[nodiscard]] CodecChoice chooseCodec(const HelloMessage& hello, bool h264);

struct RenderMessage {
    std::uint64_t id = 0;
    int width = 0;
    int height = 0;
    std::optional<int> quality;
    std::optional<QualityPreset> preset;
    std::optional<Camera> camera;
    // Checked against the schema: every name declared, every value of its
    // type and in its range.
    std::vector<std::pair<std::string, ParameterValue>> params;
    // A view preset, or a story at time t (seconds), by name: its camera and
    // parameters, with `camera` and `params` on top (ViewLibary resolves them).
    std::optional<std::string> view;
    std::optional<std::string> story;
    // An unsaved story, {"steps": [...]} over the presets folder's presets,
    // as JSON text (the studio's draft); excludes `story` and `view`.
    std::optional<std::string> storyDraft;
    std::optional<double> t;
    // This frame's codec instead of the connection's ("codec"), e.g. a JPEG
    // for the resting frame of an H.264 connection.
    std::optional<FrameCodec> codec;
    // An H.264 connection's stream restarts with an IDR at this frame
    // ("keyframe": true), as its decoder asks after an error.
    bool keyframe = false;
};

// {"type":"tour","action":"start"|"join"|"leave","tour":id,"key":secret}:
// one connection presents, others join by id and receive its frames.
struct TourMessage {
    enum class Action : std::uint8_t { Start, Join, Leave };
    Action action = Action::Start;
    std::string tour; // the id, for join
    std::string key;  // the presenter's secret, for start (empty: none)
    // For join: the viewer's H.264 decoder lost its place, the tour's next
    // frame should be an IDR.
    bool keyframe = false;
};

using ClientMessage = std::variant<HelloMessage, RenderMessage, TourMessage, ProtocolError>;

// Parses one text message. Never throws for bad input: a ProtocolError says
// what was wrong.
[[nodiscard]] ClientMessage parseClientMessage(std::string_view text,
                                               const std::shared_ptr<const ParameterSchema>& schema,
                                               const ProtocolLimits& limits);

// {"type":"error","id":...,"code":...,"message":...}
[[nodiscard]] std::string errorJson(const ProtocolError& error);
// {"type":"dropped","id":...,"replaced_by":...}
[[nodiscard]] std::string droppedJson(std::uint64_t id, std::uint64_t replacedBy);

// Where a frame came from, with the frame cache on (Uncached: the cache is
// off). Reprojected: a cached frame of a nearby camera warped to this one,
// a provisional answer the exact frame follows unless a newer render
// replaces it.
enum class FrameSource : std::uint8_t { Uncached, Miss, Hit, Shared, Reprojected };
// "miss", "hit", "shared", "reprojected"; nullptr for Uncached (no "cache"
// field).
[[nodiscard]] const char* frameSourceName(FrameSource source) noexcept;

struct FrameInfo {
    std::uint64_t id = 0;
    int width = 0;
    int height = 0;
    int worker = 0;
    std::string device;
    double queueMs = 0.0;
    double renderMs = 0.0;
    double encodeMs = 0.0;
    std::size_t bytes = 0;
    // The cost balancer's estimate of renderMs when the render was queued
    // (absent with the other policies).
    std::optional<double> estimateMs;
    // With the frame cache on: rendered for this request, from the cache,
    // or another connection's render of the same state, in flight when this
    // one came ("miss", "hit", "shared" on the wire).
    FrameSource cache = FrameSource::Uncached;
    // The quality preset it was rendered at: the request's, or the one the
    // deadline chose ("quality" on the wire); none: the request's own
    // parameters at full size.
    std::optional<QualityPreset> preset;
    // A reprojected frame's distance from the cached frame it was warped
    // from: the angle (degrees) and the dolly (|ln| of the distance ratio).
    std::optional<double> reprojectDegrees;
    std::optional<double> reprojectDolly;
    // The tour this frame was presented in, for its viewers; else empty.
    std::string tour;
    // The picture that follows: a JPEG, or an H.264 access unit, which is
    // a keyframe when it decodes on its own (an IDR; every JPEG is one).
    FrameCodec codec = FrameCodec::Jpeg;
    bool keyframe = true;
};
// {"type":"frame",...}; the picture of `bytes` bytes follows as a binary
// message.
[[nodiscard]] std::string frameJson(const FrameInfo& frame);

// The camera as JSON {"eye","target","up","fov_deg"}.
[[nodiscard]] std::string cameraJson(const Camera& camera);

} // namespace marion::server
