#pragma once
// Render parameters: declared once each (name, type, range, default, group,
// one-line description), derived from the cell's layers, validated on every
// set. A value out of range, of the wrong type or under an unknown name is a
// ConfigError that says so; nothing is clamped in silence. Names are
// "<layer>.<property>" or "effects.<property>".

#include <marion/core/Export.h>

#include <glm/vec3.hpp>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace marion {

enum class ParameterType : std::uint8_t { Bool, Number, Integer, Colour };

// "bool", "number", "integer", "colour".
[[nodiscard]] MARION_EXPORT const char* parameterTypeName(ParameterType type) noexcept;

// bool, a number (integers too), or a colour (sRGB, each channel 0..1).
using ParameterValue = std::variant<bool, double, glm::vec3>;

// How a parameter changes the frame time, for the balancer to time it at
// start-up (balancer/CostTable.h, CostSetting): the values to render it at
// besides its default, the value that skips its passes, and the switch
// that must be on for it to matter (a sample count needs its effect). A
// parameter without one is taken not to change the frame time.
struct FrameCostHint {
    std::vector<double> samples;
    std::optional<double> off;
    std::string gate; // a parameter with a hint of its own, or empty
};

struct ParameterSpec {
    std::string name;
    ParameterType type = ParameterType::Number;
    double min = 0.0; // numbers and integers
    double max = 1.0;
    ParameterValue defaultValue = 0.0;
    std::string group;       // the layer's name, or "effects"
    std::string description; // one line
    FrameCostHint cost;      // samples empty: does not change the frame time
};

class MARION_EXPORT ParameterSchema {
public:
    // Declares a parameter; aborts on a duplicate name or a default outside
    // its own range (bugs in the declaring code).
    void add(ParameterSpec spec);
    // Declares how `name` changes the frame time; aborts when it is not a
    // number or integer, a value is outside its range, or the gate is not a
    // hinted parameter without a gate of its own (bugs in the declaring code).
    void hintFrameCost(std::string_view name, FrameCostHint hint);
    // The declaration of `name`, or nullptr.
    [[nodiscard]] const ParameterSpec* find(std::string_view name) const noexcept;
    [[nodiscard]] const std::vector<ParameterSpec>& specs() const noexcept { return mSpecs; }
    // The schema as JSON: {"parameters": [{"name", "type", "min", "max",
    // "default", "group", "description"}]} in declaration order.
    [[nodiscard]] std::string toJson() const;

private:
    std::vector<ParameterSpec> mSpecs;
};

class MARION_EXPORT ParameterSet {
public:
    // Every parameter of `schema` at its default.
    explicit ParameterSet(std::shared_ptr<const ParameterSchema> schema);

    // Sets `name`. Throws ConfigError for an unknown name (naming the closest
    // known one), a value of another type, or one outside the declared range.
    void set(std::string_view name, const ParameterValue& value);
    // Parses `text` by the parameter's type ("true"/"false", a number, an
    // integer, "#rrggbb" or "r,g,b" with channels 0..1) and sets it; throws
    // ConfigError naming the parameter and what was wrong.
    void setFromString(std::string_view name, std::string_view text);

    // Values; abort when the name is unknown or of another type (code bugs:
    // names used by the renderer are declared by the same code).
    [[nodiscard]] bool flag(std::string_view name) const;
    [[nodiscard]] double number(std::string_view name) const;
    [[nodiscard]] int integer(std::string_view name) const;
    [[nodiscard]] glm::vec3 colour(std::string_view name) const;

    [[nodiscard]] const ParameterSchema& schema() const noexcept { return *mSchema; }
    // Every value, in declaration order, as canonical JSON (frame-cache keys).
    [[nodiscard]] std::string canonical() const;

private:
    [[nodiscard]] std::size_t indexOf(std::string_view name) const;
    std::shared_ptr<const ParameterSchema> mSchema;
    std::vector<ParameterValue> mValues;
};

} // namespace marion
