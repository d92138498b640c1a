// Protocol version 1's parsing (server/src/Protocol.h): each way a client
// message can be wrong gets its code, the id when it could be read, and a
// message that names the field.
#include "Protocol.h"

#include <marion/data/CellData.h>
#include <marion/scenes/CellScene.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <string>

namespace marion::server {
namespace {

std::shared_ptr<const ParameterSchema> schema() {
    CellData cell;
    cell.layers.push_back({"membrane", LayerKind::Surface, {}, {}, {}, {}});
    cell.layers.push_back({"mitochondria", LayerKind::Fibres, {}, {}, {}, {}});
    static const auto result = makeCellSchema(cell);
    return result;
}

ClientMessage parse(const std::string& text) {
    return parseClientMessage(text, schema(), ProtocolLimits{4096, 2048});
}

// The error of `text`, failing the test when it parses.
ProtocolError error(const std::string& text) {
    ClientMessage message = parse(text);
    if (auto* e = std::get_if<ProtocolError>(&message)) {
        return *e;
    }
    ADD_FAILURE() << "accepted: " << text;
    return {};
}

std::string render(const std::string& extra) {
    return R"({"type":"render","id":7,"width":64,"height":32)" + extra + "}";
}

TEST(ProtocolTest, HelloAndAMinimalRenderParse) {
    EXPECT_TRUE(std::holds_alternative<HelloMessage>(parse(R"({"type":"hello"})")));
    const ClientMessage message = parse(render(""));
    ASSERT_TRUE(std::holds_alternative<RenderMessage>(message));
    const auto& r = std::get<RenderMessage>(message);
    EXPECT_EQ(r.id, 7u);
    EXPECT_EQ(r.width, 64);
    EXPECT_EQ(r.height, 32);
    EXPECT_FALSE(r.camera);
    EXPECT_FALSE(r.quality);
    EXPECT_TRUE(r.params.empty());
}

TEST(ProtocolTest, AFullRenderKeepsEveryField) {
    const ClientMessage message = parse(render(
        R"(,"quality":70,"preset":"low","unknown_field":[1],
           "camera":{"eye":[1,2,3],"target":[0,0,0],"up":[0,1,0],"fov_deg":30},
           "params":{"mitochondria.visible":false,"membrane.opacity":0.5,
                     "membrane.colour":"#ff8000","mitochondria.colour":[0,0.5,1]})"));
    ASSERT_TRUE(std::holds_alternative<RenderMessage>(message))
        << std::get<ProtocolError>(message).message;
    const auto& r = std::get<RenderMessage>(message);
    EXPECT_EQ(r.quality, 70);
    EXPECT_EQ(r.preset, QualityPreset::Low);
    ASSERT_TRUE(r.camera);
    EXPECT_EQ(r.camera->eye, glm::vec3(1, 2, 3));
    EXPECT_EQ(r.camera->up, glm::vec3(0, 1, 0));
    EXPECT_FLOAT_EQ(r.camera->fovDeg, 30.0f);
    ASSERT_EQ(r.params.size(), 4u);
    ParameterSet set(schema());
    for (const auto& [name, value] : r.params) {
        set.set(name, value);
    }
    EXPECT_FALSE(set.flag("mitochondria.visible"));
    EXPECT_DOUBLE_EQ(set.number("membrane.opacity"), 0.5);
    EXPECT_NEAR(set.colour("membrane.colour").g, 128.0 / 255.0, 1e-6);
    EXPECT_EQ(set.colour("mitochondria.colour"), glm::vec3(0, 0.5f, 1));
}

TEST(ProtocolTest, ACameraWithoutUpLooksWithZUp) {
    const auto message = parse(render(R"(,"camera":{"eye":[0,-5,0],"target":[0,0,0]})"));
    ASSERT_TRUE(std::holds_alternative<RenderMessage>(message));
    EXPECT_EQ(std::get<RenderMessage>(message).camera->up, glm::vec3(0, 0, 1));
}

TEST(ProtocolTest, TextThatIsNotJsonIsBadJson) {
    for (const char* text :
         {"", "nope", "{", R"({"type":"hello",})", R"({"a":NaN})", R"({"a":Infinity})",
          R"({"a":-Infinity})", R"({"a":1e400})", "\xff\xfe"}) {
        const ProtocolError e = error(text);
        EXPECT_EQ(e.code, ErrorCode::BadJson) << text;
        EXPECT_FALSE(e.id) << text;
    }
}

TEST(ProtocolTest, DeepNestingIsRefusedWhileParsing) {
    const std::string deep = std::string(10000, '[') + std::string(10000, ']');
    const ProtocolError e = error(deep);
    EXPECT_EQ(e.code, ErrorCode::BadJson);
    EXPECT_NE(e.message.find("nests deeper"), std::string::npos) << e.message;
    // 32 levels, the message object included, are fine; 33 are not.
    const auto nested = [](int arrays) {
        return R"({"type":"hello","x":)" + std::string(static_cast<std::size_t>(arrays), '[') +
               std::string(static_cast<std::size_t>(arrays), ']') + "}";
    };
    EXPECT_TRUE(std::holds_alternative<HelloMessage>(parse(nested(31))));
    EXPECT_EQ(error(nested(32)).code, ErrorCode::BadJson);
}

TEST(ProtocolTest, MessagesThatAreNotObjectsOrOfUnknownTypeAreBadType) {
    for (const char* text :
         {"[1]", "\"hello\"", "7", "null", R"({"type":7})", R"({"type":"explode"})"}) {
        EXPECT_EQ(error(text).code, ErrorCode::BadType) << text;
    }
    EXPECT_EQ(error(R"({"id":1})").code, ErrorCode::MissingField);
}

TEST(ProtocolTest, MissingRequiredFieldsAreNamed) {
    ProtocolError e = error(R"({"type":"render","width":4,"height":4})");
    EXPECT_EQ(e.code, ErrorCode::MissingField);
    EXPECT_FALSE(e.id);
    EXPECT_NE(e.message.find("render.id"), std::string::npos);
    e = error(R"({"type":"render","id":3,"height":4})");
    EXPECT_EQ(e.code, ErrorCode::MissingField);
    EXPECT_EQ(e.id, 3u);
    EXPECT_NE(e.message.find("render.width"), std::string::npos);
    e = error(render(R"(,"camera":{"eye":[0,0,1]})"));
    EXPECT_EQ(e.code, ErrorCode::MissingField);
    EXPECT_NE(e.message.find("render.camera.target"), std::string::npos);
}

TEST(ProtocolTest, IdsMustBeIntegersAJavaScriptClientHoldsExactly) {
    EXPECT_EQ(error(R"({"type":"render","id":"7","width":4,"height":4})").code, ErrorCode::BadType);
    EXPECT_EQ(error(R"({"type":"render","id":1.5,"width":4,"height":4})").code,
              ErrorCode::OutOfRange);
    EXPECT_EQ(error(R"({"type":"render","id":-1,"width":4,"height":4})").code,
              ErrorCode::OutOfRange);
    EXPECT_EQ(error(R"({"type":"render","id":9007199254740992,"width":4,"height":4})").code,
              ErrorCode::OutOfRange);
    const auto ok = parse(R"({"type":"render","id":9007199254740991,"width":4,"height":4})");
    ASSERT_TRUE(std::holds_alternative<RenderMessage>(ok));
    EXPECT_EQ(std::get<RenderMessage>(ok).id, 9007199254740991u);
    // 3.0 is an integer written as a float: accepted.
    EXPECT_TRUE(std::holds_alternative<RenderMessage>(
        parse(R"({"type":"render","id":3.0,"width":4,"height":4})")));
}

TEST(ProtocolTest, SizesOutsideOneToTheCapAreRefusedWithTheirCode) {
    for (const char* size : {"0", "-5", "2.5"}) {
        const ProtocolError e =
            error(std::string(R"({"type":"render","id":1,"width":)") + size + R"(,"height":4})");
        EXPECT_EQ(e.code, ErrorCode::OutOfRange) << size;
        EXPECT_EQ(e.id, 1u);
    }
    EXPECT_EQ(error(R"({"type":"render","id":1,"width":4097,"height":4})").code,
              ErrorCode::TooLarge);
    EXPECT_EQ(error(R"({"type":"render","id":1,"width":4,"height":2049})").code,
              ErrorCode::TooLarge);
    EXPECT_EQ(error(R"({"type":"render","id":1,"width":1e300,"height":4})").code,
              ErrorCode::TooLarge);
    EXPECT_EQ(error(R"({"type":"render","id":1,"width":"640","height":4})").code,
              ErrorCode::BadType);
    // The edges themselves are fine.
    EXPECT_TRUE(std::holds_alternative<RenderMessage>(
        parse(R"({"type":"render","id":1,"width":4096,"height":1})")));
}

TEST(ProtocolTest, QualityAndPresetAreChecked) {
    EXPECT_EQ(error(render(R"(,"quality":0)")).code, ErrorCode::OutOfRange);
    EXPECT_EQ(error(render(R"(,"quality":101)")).code, ErrorCode::OutOfRange);
    EXPECT_EQ(error(render(R"(,"quality":"high")")).code, ErrorCode::BadType);
    const ProtocolError e = error(render(R"(,"preset":"ultra")"));
    EXPECT_EQ(e.code, ErrorCode::OutOfRange);
    EXPECT_NE(e.message.find("low"), std::string::npos) << e.message;
}

TEST(ProtocolTest, DegenerateOrMalformedCamerasAreRefused) {
    const std::pair<const char*, ErrorCode> cases[] = {
        {R"("camera":7)", ErrorCode::BadType},
        {R"("camera":{"eye":[0,0],"target":[0,0,0]})", ErrorCode::BadType},
        {R"("camera":{"eye":"here","target":[0,0,0]})", ErrorCode::BadType},
        {R"("camera":{"eye":[0,0,"1"],"target":[0,0,0]})", ErrorCode::BadType},
        {R"("camera":{"eye":[1,2,3],"target":[1,2,3]})", ErrorCode::OutOfRange},
        {R"("camera":{"eye":[0,0,5],"target":[0,0,0],"up":[0,0,1]})", ErrorCode::OutOfRange},
        {R"("camera":{"eye":[0,0,5],"target":[0,0,0],"up":[0,0,0]})", ErrorCode::OutOfRange},
        {R"("camera":{"eye":[0,-5,0],"target":[0,0,0],"fov_deg":0})", ErrorCode::OutOfRange},
        {R"("camera":{"eye":[0,-5,0],"target":[0,0,0],"fov_deg":200})", ErrorCode::OutOfRange},
        {R"("camera":{"eye":[1e38,0,0],"target":[0,0,0]})", ErrorCode::OutOfRange},
    };
    for (const auto& [camera, code] : cases) {
        const ProtocolError e = error(render(std::string(",") + camera));
        EXPECT_EQ(e.code, code) << camera << ": " << e.message;
        EXPECT_EQ(e.id, 7u);
        EXPECT_NE(e.message.find("render.camera"), std::string::npos) << e.message;
    }
}

TEST(ProtocolTest, ParametersAreCheckedByTheSchema) {
    ProtocolError e = error(render(R"(,"params":{"membrane.opacityy":0.5})"));
    EXPECT_EQ(e.code, ErrorCode::UnknownParameter);
    EXPECT_NE(e.message.find("did you mean \"membrane.opacity\""), std::string::npos) << e.message;
    e = error(render(R"(,"params":{"membrane.opacity":1.5})"));
    EXPECT_EQ(e.code, ErrorCode::OutOfRange);
    EXPECT_NE(e.message.find("membrane.opacity"), std::string::npos) << e.message;
    EXPECT_EQ(error(render(R"(,"params":{"membrane.visible":1})")).code, ErrorCode::BadType);
    EXPECT_EQ(error(render(R"(,"params":{"membrane.opacity":true})")).code, ErrorCode::BadType);
    EXPECT_EQ(error(render(R"(,"params":{"membrane.colour":"#12345"})")).code,
              ErrorCode::OutOfRange);
    EXPECT_EQ(error(render(R"(,"params":{"membrane.colour":[0,0,2]})")).code,
              ErrorCode::OutOfRange);
    EXPECT_EQ(error(render(R"(,"params":[1])")).code, ErrorCode::BadType);
    EXPECT_EQ(error(render(R"(,"params":{"effects.ao_samples":2.5})")).code, ErrorCode::OutOfRange);
}

TEST(ProtocolTest, AnswersAreJsonWithTheDocumentedFields) {
    using nlohmann::json;
    const json err = json::parse(errorJson({std::nullopt, ErrorCode::BadJson, "why"}));
    EXPECT_EQ(err["type"], "error");
    EXPECT_TRUE(err["id"].is_null());
    EXPECT_EQ(err["code"], "bad_json");
    EXPECT_EQ(err["message"], "why");
    EXPECT_EQ(json::parse(errorJson({5, ErrorCode::Internal, "x"}))["id"], 5);
    const json dropped = json::parse(droppedJson(4, 5));
    EXPECT_EQ(dropped["id"], 4);
    EXPECT_EQ(dropped["replaced_by"], 5);
    const json frame = json::parse(frameJson({9, 64, 32, 1, "gpu", 0.5, 12.25, 1.5, 1234}));
    for (const char* key : {"type", "id", "width", "height", "worker", "device", "queue_ms",
                            "render_ms", "encode_ms", "bytes", "codec", "keyframe"}) {
        EXPECT_TRUE(frame.contains(key)) << key;
    }
    EXPECT_EQ(frame["bytes"], 1234);
    EXPECT_EQ(frame["codec"], "jpeg");
    EXPECT_EQ(frame["keyframe"], true);
    FrameInfo predicted;
    predicted.codec = FrameCodec::H264;
    predicted.keyframe = false;
    const json unit = json::parse(frameJson(predicted));
    EXPECT_EQ(unit["codec"], "h264");
    EXPECT_EQ(unit["keyframe"], false);
    // Invalid UTF-8 in a message (from a client's bytes) never breaks the JSON.
    const std::string withBadByte = errorJson({1, ErrorCode::BadType, "bad \xff byte"});
    EXPECT_TRUE(json::accept(withBadByte)) << withBadByte;
}

TEST(ProtocolTest, TheHelloChoosesTheFirstCodecThisServerSends) {
    const auto hello = [](const std::string& codecs) {
        ClientMessage message = parse(R"({"type":"hello","codecs":)" + codecs + "}");
        EXPECT_TRUE(std::holds_alternative<HelloMessage>(message)) << codecs;
        return std::get<HelloMessage>(message);
    };
    EXPECT_FALSE(std::get<HelloMessage>(parse(R"({"type":"hello"})")).codecs);
    CodecChoice choice = chooseCodec(hello(R"(["h264","jpeg"])"), true);
    EXPECT_EQ(choice.codec, FrameCodec::H264);
    EXPECT_TRUE(choice.warnings.empty());
    EXPECT_EQ(chooseCodec(hello(R"(["jpeg","h264"])"), true).codec, FrameCodec::Jpeg);
    // Off here: JPEG, saying so.
    choice = chooseCodec(hello(R"(["h264","jpeg"])"), false);
    EXPECT_EQ(choice.codec, FrameCodec::Jpeg);
    ASSERT_EQ(choice.warnings.size(), 1U);
    EXPECT_NE(choice.warnings[0].find("off"), std::string::npos);
    // Unknown names are warned about, and skipped in order.
    choice = chooseCodec(hello(R"(["vp9","h264"])"), true);
    EXPECT_EQ(choice.codec, FrameCodec::H264);
    ASSERT_EQ(choice.warnings.size(), 1U);
    EXPECT_NE(choice.warnings[0].find("vp9"), std::string::npos);
    // Nothing usable (or nothing at all): JPEG and a warning.
    EXPECT_EQ(chooseCodec(hello(R"(["av1"])"), true).warnings.size(), 2U);
    EXPECT_EQ(chooseCodec(hello("[]"), true).codec, FrameCodec::Jpeg);
    EXPECT_EQ(chooseCodec(hello("[]"), true).warnings.size(), 1U);
    // Malformed lists are errors that name the field.
    for (const char* bad :
         {R"("h264")", "[1]", R"([""])",
          R"(["jpeg","jpeg","jpeg","jpeg","jpeg","jpeg","jpeg","jpeg","jpeg"])"}) {
        const ProtocolError e = error(std::string(R"({"type":"hello","codecs":)") + bad + "}");
        EXPECT_EQ(e.code, ErrorCode::BadType) << bad;
        EXPECT_NE(e.message.find("hello.codecs"), std::string::npos) << e.message;
    }
}

TEST(ProtocolTest, ARenderMayNameItsCodecAndAskForAKeyframe) {
    const auto r = std::get<RenderMessage>(parse(render(R"(,"codec":"jpeg","keyframe":true)")));
    EXPECT_EQ(r.codec, FrameCodec::Jpeg);
    EXPECT_TRUE(r.keyframe);
    EXPECT_FALSE(std::get<RenderMessage>(parse(render(""))).codec);
    EXPECT_EQ(error(render(R"(,"codec":"png")")).code, ErrorCode::OutOfRange);
    EXPECT_EQ(error(render(R"(,"codec":1)")).code, ErrorCode::BadType);
    EXPECT_EQ(error(render(R"(,"keyframe":"yes")")).code, ErrorCode::BadType);
    // The pixel cap: 4096 x 2048 sides, but not both at once past max_pixels.
    const ClientMessage big =
        parseClientMessage(R"({"type":"render","id":1,"width":4000,"height":2000})", schema(),
                           ProtocolLimits{4096, 2048, 1920 * 1080});
    ASSERT_TRUE(std::holds_alternative<ProtocolError>(big));
    EXPECT_EQ(std::get<ProtocolError>(big).code, ErrorCode::TooLarge);
    EXPECT_NE(std::get<ProtocolError>(big).message.find("max_pixels"), std::string::npos);
}

TEST(ProtocolTest, EveryErrorCodeHasASnakeCaseName) {
    for (std::size_t i = 0; i < ERROR_CODE_COUNT; ++i) {
        const std::string name = errorCodeName(static_cast<ErrorCode>(i));
        EXPECT_FALSE(name.empty());
        EXPECT_EQ(name.find_first_not_of("abcdefghijklmnopqrstuvwxyz_"), std::string::npos) << name;
    }
}

} // namespace
} // namespace marion::server
