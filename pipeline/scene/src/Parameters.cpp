#include <marion/core/Assert.h>
#include <marion/core/Error.h>
#include <marion/scene/Parameters.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>

namespace marion {
namespace {

nlohmann::json toJson(const ParameterValue& value) {
    if (const bool* b = std::get_if<bool>(&value)) {
        return *b;
    }
    if (const double* d = std::get_if<double>(&value)) {
        return *d;
    }
    const glm::vec3& c = std::get<glm::vec3>(value);
    return {c.r, c.g, c.b};
}

std::string describe(const ParameterValue& value) {
    return toJson(value).dump();
}

bool inRange(const ParameterSpec& spec, const ParameterValue& value) {
    switch (spec.type) {
    case ParameterType::Bool:
        return std::holds_alternative<bool>(value);
    case ParameterType::Number:
    case ParameterType::Integer: {
        const double* d = std::get_if<double>(&value);
        if (d == nullptr || !std::isfinite(*d) || *d < spec.min || *d > spec.max) {
            return false;
        }
        return spec.type == ParameterType::Number || std::floor(*d) == *d;
    }
    case ParameterType::Colour: {
        const glm::vec3* c = std::get_if<glm::vec3>(&value);
        if (c == nullptr) {
            return false;
        }
        for (int i = 0; i < 3; ++i) {
            if (!std::isfinite((*c)[i]) || (*c)[i] < 0.0f || (*c)[i] > 1.0f) {
                return false;
            }
        }
        return true;
    }
    }
    return false;
}

// Levenshtein distance, for "did you mean".
std::size_t editDistance(std::string_view a, std::string_view b) {
    std::vector<std::size_t> row(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) {
        row[j] = j;
    }
    for (std::size_t i = 1; i <= a.size(); ++i) {
        std::size_t diagonal = row[0];
        row[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            const std::size_t up = row[j];
            row[j] =
                std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
            diagonal = up;
        }
    }
    return row[b.size()];
}

bool parseDouble(std::string_view text, double& value) {
    const char* end = text.data() + text.size();
    const auto [ptr, ec] = std::from_chars(text.data(), end, value);
    return ec == std::errc{} && ptr == end;
}

} // namespace

const char* parameterTypeName(ParameterType type) noexcept {
    switch (type) {
    case ParameterType::Bool:
        return "bool";
    case ParameterType::Number:
        return "number";
    case ParameterType::Integer:
        return "integer";
    case ParameterType::Colour:
        return "colour";
    }
    return "?";
}

void ParameterSchema::add(ParameterSpec spec) {
    MARION_ASSERT(find(spec.name) == nullptr, "ParameterSchema::add(): duplicate parameter name");
    MARION_ASSERT(inRange(spec, spec.defaultValue),
                  "ParameterSchema::add(): default outside its range");
    mSpecs.push_back(std::move(spec));
}

void ParameterSchema::hintFrameCost(std::string_view name, FrameCostHint hint) {
    const auto it = std::find_if(mSpecs.begin(), mSpecs.end(),
                                 [name](const ParameterSpec& spec) { return spec.name == name; });
    MARION_ASSERT(it != mSpecs.end(), "ParameterSchema::hintFrameCost(): no such parameter");
    MARION_ASSERT(it->type == ParameterType::Number || it->type == ParameterType::Integer,
                  "ParameterSchema::hintFrameCost(): only numbers change frame time by degree");
    MARION_ASSERT(!hint.samples.empty(), "ParameterSchema::hintFrameCost(): no values to time");
    for (const double value : hint.samples) {
        MARION_ASSERT(inRange(*it, value), "ParameterSchema::hintFrameCost(): value out of range");
    }
    MARION_ASSERT(!hint.off || inRange(*it, *hint.off),
                  "ParameterSchema::hintFrameCost(): off value out of range");
    if (!hint.gate.empty()) {
        const ParameterSpec* gate = find(hint.gate);
        MARION_ASSERT(gate != nullptr && gate != &*it && !gate->cost.samples.empty() &&
                          gate->cost.gate.empty(),
                      "ParameterSchema::hintFrameCost(): a gate is a hinted parameter without "
                      "a gate of its own");
    }
    it->cost = std::move(hint);
}

const ParameterSpec* ParameterSchema::find(std::string_view name) const noexcept {
    const auto it = std::find_if(mSpecs.begin(), mSpecs.end(),
                                 [name](const ParameterSpec& spec) { return spec.name == name; });
    return it == mSpecs.end() ? nullptr : &*it;
}

std::string ParameterSchema::toJson() const {
    nlohmann::json parameters = nlohmann::json::array();
    for (const ParameterSpec& spec : mSpecs) {
        nlohmann::json entry = {{"name", spec.name},
                                {"type", parameterTypeName(spec.type)},
                                {"default", marion::toJson(spec.defaultValue)},
                                {"group", spec.group},
                                {"description", spec.description}};
        if (spec.type == ParameterType::Number || spec.type == ParameterType::Integer) {
            entry["min"] = spec.min;
            entry["max"] = spec.max;
        }
        parameters.push_back(std::move(entry));
    }
    return nlohmann::json({{"parameters", parameters}}).dump();
}

ParameterSet::ParameterSet(std::shared_ptr<const ParameterSchema> schema)
    : mSchema(std::move(schema)) {
    MARION_ASSERT(mSchema != nullptr, "ParameterSet::ParameterSet(): no schema");
    for (const ParameterSpec& spec : mSchema->specs()) {
        mValues.push_back(spec.defaultValue);
    }
}

std::size_t ParameterSet::indexOf(std::string_view name) const {
    const auto& specs = mSchema->specs();
    for (std::size_t i = 0; i < specs.size(); ++i) {
        if (specs[i].name == name) {
            return i;
        }
    }
    std::string closest;
    std::size_t best = SIZE_MAX;
    for (const ParameterSpec& spec : specs) {
        const std::size_t d = editDistance(name, spec.name);
        if (d < best) {
            best = d;
            closest = spec.name;
        }
    }
    throw ConfigError("unknown parameter \"" + std::string(name) + "\"" +
                      (closest.empty() || best > name.size() / 2 + 2
                           ? std::string()
                           : "; did you mean \"" + closest + "\"?"));
}

void ParameterSet::set(std::string_view name, const ParameterValue& value) {
    const std::size_t i = indexOf(name);
    const ParameterSpec& spec = mSchema->specs()[i];
    if (!inRange(spec, value)) {
        std::string expected = parameterTypeName(spec.type);
        if (spec.type == ParameterType::Number || spec.type == ParameterType::Integer) {
            expected += " in [" + nlohmann::json(spec.min).dump() + ", " +
                        nlohmann::json(spec.max).dump() + "]";
        } else if (spec.type == ParameterType::Colour) {
            expected += " with channels in [0, 1]";
        }
        throw ConfigError("parameter \"" + spec.name + "\" must be a " + expected + ", not " +
                          describe(value));
    }
    mValues[i] = value;
}

void ParameterSet::setFromString(std::string_view name, std::string_view text) {
    const std::size_t i = indexOf(name);
    const ParameterSpec& spec = mSchema->specs()[i];
    const auto fail = [&](const char* expected) {
        throw ConfigError("parameter \"" + spec.name + "\": \"" + std::string(text) + "\" is not " +
                          expected);
    };
    switch (spec.type) {
    case ParameterType::Bool:
        if (text == "true" || text == "1" || text == "on") {
            set(name, true);
        } else if (text == "false" || text == "0" || text == "off") {
            set(name, false);
        } else {
            fail("true or false");
        }
        return;
    case ParameterType::Number:
    case ParameterType::Integer: {
        double value = 0.0;
        if (!parseDouble(text, value)) {
            fail(spec.type == ParameterType::Integer ? "an integer" : "a number");
        }
        set(name, value);
        return;
    }
    case ParameterType::Colour: {
        glm::vec3 colour(0.0f);
        if (text.size() == 7 && text[0] == '#') {
            for (int c = 0; c < 3; ++c) {
                unsigned byte = 0;
                const char* begin = text.data() + 1 + 2 * c;
                const auto [ptr, ec] = std::from_chars(begin, begin + 2, byte, 16);
                if (ec != std::errc{} || ptr != begin + 2) {
                    fail("a colour (#rrggbb or r,g,b)");
                }
                colour[c] = static_cast<float>(byte) / 255.0f;
            }
        } else {
            std::string_view rest = text;
            for (int c = 0; c < 3; ++c) {
                const std::size_t comma = rest.find(',');
                if ((c < 2) == (comma == std::string_view::npos)) {
                    fail("a colour (#rrggbb or r,g,b)");
                }
                double value = 0.0;
                if (!parseDouble(rest.substr(0, comma), value)) {
                    fail("a colour (#rrggbb or r,g,b)");
                }
                colour[c] = static_cast<float>(value);
                rest =
                    comma == std::string_view::npos ? std::string_view() : rest.substr(comma + 1);
            }
        }
        set(name, colour);
        return;
    }
    }
}

bool ParameterSet::flag(std::string_view name) const {
    const std::size_t i = indexOf(name);
    MARION_ASSERT(std::holds_alternative<bool>(mValues[i]),
                  "ParameterSet::flag(): not a bool parameter");
    return std::get<bool>(mValues[i]);
}

double ParameterSet::number(std::string_view name) const {
    const std::size_t i = indexOf(name);
    MARION_ASSERT(std::holds_alternative<double>(mValues[i]),
                  "ParameterSet::number(): not a number parameter");
    return std::get<double>(mValues[i]);
}

int ParameterSet::integer(std::string_view name) const {
    return static_cast<int>(number(name));
}

glm::vec3 ParameterSet::colour(std::string_view name) const {
    const std::size_t i = indexOf(name);
    MARION_ASSERT(std::holds_alternative<glm::vec3>(mValues[i]),
                  "ParameterSet::colour(): not a colour parameter");
    return std::get<glm::vec3>(mValues[i]);
}

std::string ParameterSet::canonical() const {
    nlohmann::json values = nlohmann::json::array();
    for (std::size_t i = 0; i < mValues.size(); ++i) {
        values.push_back({mSchema->specs()[i].name, toJson(mValues[i])});
    }
    return values.dump();
}

} // namespace marion
