// Fuzzes the WebSocket request parser, parseClientMessage
// (server/src/Protocol.h), with the input as one text message. The parser
// documents that it never throws for bad input, so no exception is expected
// at all; a message it accepts must hold what the protocol promises, and the
// error reply to one it refuses must be valid JSON.
//
// The schema is declared here, with the names, types and ranges of the cell
// scene's parameters (scenes/cell-render, makeCellSchema) for one layer of
// each kind: the parser's branches depend on a parameter's type and range,
// not on the scene, and declaring it here keeps the renderer out of this
// target.
#include "FuzzSupport.h"
#include "Protocol.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <memory>
#include <string>
#include <string_view>
#include <variant>

namespace {

using marion::fuzz::check;
using namespace marion::server;

constexpr ProtocolLimits LIMITS{4096, 2048};

std::shared_ptr<const marion::ParameterSchema> cellSchema() {
    using marion::ParameterType;
    auto schema = std::make_shared<marion::ParameterSchema>();
    const auto add = [&](const std::string& name, ParameterType type, double min, double max,
                         marion::ParameterValue value, const std::string& group) {
        schema->add({name, type, min, max, value, group, "fuzz"});
    };
    for (const std::string layer : {"membrane", "mitochondria", "nucleus"}) {
        add(layer + ".visible", ParameterType::Bool, 0, 1, true, layer);
        add(layer + ".opacity", ParameterType::Number, 0, 1, 1.0, layer);
        add(layer + ".colour", ParameterType::Colour, 0, 1, glm::vec3(0.5f), layer);
    }
    add("membrane.fresnel", ParameterType::Number, 0, 8, 3.0, "membrane");
    add("membrane.contour_colour", ParameterType::Colour, 0, 1, glm::vec3(0.0f), "membrane");
    add("mitochondria.sphere_radius_um", ParameterType::Number, 0, 2, 0.15, "mitochondria");
    add("nucleus.window", ParameterType::Number, 0.001, 1, 0.6, "nucleus");
    add("nucleus.step_um", ParameterType::Number, 0.005, 5, 0.1, "nucleus");
    add("effects.ao_samples", ParameterType::Integer, 1, 64, 16.0, "effects");
    add("effects.dof_focus_um", ParameterType::Number, 0, 1e6, 0.0, "effects");
    add("effects.fog", ParameterType::Number, 0, 1, 0.0, "effects");
    add("effects.background", ParameterType::Colour, 0, 1, glm::vec3(1.0f), "effects");
    return schema;
}

bool isJson(const std::string& text) {
    return nlohmann::json::accept(text);
}

void checkRender(const RenderMessage& render, const marion::ParameterSchema& schema,
                 const std::shared_ptr<const marion::ParameterSchema>& shared) {
    check(render.id <= (std::uint64_t{1} << 53) - 1, "render.id is at most 2^53-1");
    check(render.width >= 1 && render.width <= LIMITS.maxWidth, "render.width is 1..maxWidth");
    check(render.height >= 1 && render.height <= LIMITS.maxHeight, "render.height is 1..maxHeight");
    check(!render.quality || (*render.quality >= 1 && *render.quality <= 100),
          "render.quality is 1..100");
    if (render.camera) {
        const marion::Camera& camera = *render.camera;
        check(marion::fuzz::finite(camera.eye) && marion::fuzz::finite(camera.target) &&
                  marion::fuzz::finite(camera.up) && std::isfinite(camera.fovDeg),
              "render.camera is finite");
        try {
            camera.validate();
        } catch (const marion::ConfigError& error) {
            marion::fuzz::fail(std::string("invariant broken: an accepted camera validates: ") +
                               error.what());
        }
        check(isJson(cameraJson(camera)), "cameraJson gives JSON");
    }
    marion::ParameterSet set(shared);
    for (const auto& [name, value] : render.params) {
        const marion::ParameterSpec* spec = schema.find(name);
        check(spec != nullptr, "render.params names only declared parameters");
        switch (spec->type) {
        case marion::ParameterType::Bool:
            check(std::holds_alternative<bool>(value), "a bool parameter gets a bool");
            break;
        case marion::ParameterType::Number:
        case marion::ParameterType::Integer:
            check(std::holds_alternative<double>(value), "a number parameter gets a number");
            break;
        case marion::ParameterType::Colour:
            check(std::holds_alternative<glm::vec3>(value), "a colour parameter gets a colour");
            break;
        }
        try {
            set.set(name, value);
        } catch (const marion::ConfigError& error) {
            marion::fuzz::fail(std::string("invariant broken: an accepted parameter value sets: ") +
                               error.what());
        }
    }
    check(!(render.view && render.story), "render.view and render.story exclude each other");
    check(!render.view || !render.view->empty(), "render.view is a non-empty name");
    check(!render.story || !render.story->empty(), "render.story is a non-empty name");
    check(render.t.has_value() == render.story.has_value(), "render.t comes with render.story");
    check(!render.t || std::isfinite(*render.t), "render.t is finite");
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static const std::shared_ptr<const marion::ParameterSchema> schema = cellSchema();
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    try {
        const ClientMessage message = parseClientMessage(text, schema, LIMITS);
        if (const auto* render = std::get_if<RenderMessage>(&message)) {
            checkRender(*render, *schema, schema);
        } else if (const auto* error = std::get_if<ProtocolError>(&message)) {
            check(!error->message.empty(), "a protocol error says what is wrong");
            check(error->code != ErrorCode::Internal, "bad input is not an internal error");
            check(isJson(errorJson(*error)), "errorJson gives JSON");
        }
    } catch (...) {
        marion::fuzz::unexpectedException("parseClientMessage");
    }
    return 0;
}
