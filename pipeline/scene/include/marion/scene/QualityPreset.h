#pragma once
// Quality presets: what the server trades for frame time when it is busy or
// a client asks for speed. Each preset is a point on the measured Pareto
// front of error against time (bench/README.md, "Quality study"): the
// resolution the frame is rendered at (the client scales it up), the sample
// counts of ambient occlusion and depth of field, the coarsest volume step,
// and the JPEG quality.

#include <marion/core/Export.h>
#include <marion/scene/Parameters.h>

#include <string_view>

namespace marion {

struct CellData;

enum class QualityPreset { Low, Medium, High };

struct QualitySettings {
    float resolutionScale = 1.0f; // of the requested frame size, (0, 1]
    int aoSamples = 16;           // effects.ao_samples
    int dofSamples = 16;          // effects.dof_samples
    float volumeStepUm = 0.1f;    // every volume layer's step_um at least this
    int jpegQuality = 85;
};

// The settings of `preset` (values from the quality study).
[[nodiscard]] MARION_EXPORT QualitySettings qualitySettings(QualityPreset preset) noexcept;

// "low", "medium" or "high"; throws ConfigError naming the choices otherwise.
[[nodiscard]] MARION_EXPORT QualityPreset parseQualityPreset(std::string_view name);
[[nodiscard]] MARION_EXPORT const char* qualityPresetName(QualityPreset preset) noexcept;

// Applies `settings` to the parameters of a cell frame: sample counts, the
// volume layers' steps (never finer than the user asked), and every size in
// pixels (contours, halos, blur radii) scaled by resolutionScale so the
// picture keeps its look when rendered smaller and scaled up. Throws
// ConfigError when `parameters` lack a parameter of `cell`'s schema.
MARION_EXPORT void applyQuality(const QualitySettings& settings, const CellData& cell,
                                ParameterSet& parameters);

} // namespace marion
