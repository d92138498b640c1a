#pragma once
// Compiling and linking expanded GLSL sources into a program object.

#include <marion/core/Export.h>
#include <marion/gl/GlObject.h>
#include <marion/gl/ShaderSource.h>

#include <cstdint>
#include <span>
#include <string_view>

namespace marion {

enum class ShaderStage : std::uint8_t { Vertex, Fragment, Geometry, Compute };

struct ShaderStageSource {
    ShaderStage stage;
    const ShaderSource* source;
};

// Compiles every stage and links them in the current context; `label` names
// the program in KHR_debug output and in errors. Throws ShaderError with the
// driver's log mapped to file:line (see mapInfoLog).
[[nodiscard]] MARION_EXPORT gl::Program linkProgram(std::span<const ShaderStageSource> stages,
                                                    std::string_view label);

} // namespace marion
