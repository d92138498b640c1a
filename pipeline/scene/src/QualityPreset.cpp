#include <marion/core/Error.h>
#include <marion/data/CellData.h>
#include <marion/scene/QualityPreset.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

namespace marion {
namespace {

// Parameters measured in pixels of the rendered frame, per layer kind.
constexpr std::array<const char*, 2> SURFACE_PIXEL_SIZES{"contour_width", "halo_width"};
constexpr std::array<const char*, 1> FIBRE_PIXEL_SIZES{"blur_radius"};

void scaleNumber(ParameterSet& parameters, const std::string& name, double scale) {
    parameters.set(name, parameters.number(name) * scale);
}

} // namespace

QualitySettings qualitySettings(QualityPreset preset) noexcept {
    // From the Pareto fronts of bench/README.md ("Quality study").
    switch (preset) {
    case QualityPreset::Low:
        return {0.5f, 4, 8, 0.4f, 75};
    case QualityPreset::Medium:
        return {0.75f, 8, 16, 0.2f, 85};
    case QualityPreset::High:
        break;
    }
    return {1.0f, 16, 32, 0.1f, 90};
}

QualityPreset parseQualityPreset(std::string_view name) {
    for (const QualityPreset preset :
         {QualityPreset::Low, QualityPreset::Medium, QualityPreset::High}) {
        if (name == qualityPresetName(preset)) {
            return preset;
        }
    }
    throw ConfigError("quality preset must be low, medium or high, not \"" + std::string(name) +
                      "\"");
}

const char* qualityPresetName(QualityPreset preset) noexcept {
    switch (preset) {
    case QualityPreset::Low:
        return "low";
    case QualityPreset::Medium:
        return "medium";
    case QualityPreset::High:
        break;
    }
    return "high";
}

void applyQuality(const QualitySettings& settings, const CellData& cell, ParameterSet& parameters) {
    if (!(settings.resolutionScale > 0.0f && settings.resolutionScale <= 1.0f)) {
        throw ConfigError("quality resolution scale must be in (0, 1], not " +
                          std::to_string(settings.resolutionScale));
    }
    parameters.set("effects.ao_samples", static_cast<double>(settings.aoSamples));
    parameters.set("effects.dof_samples", static_cast<double>(settings.dofSamples));
    const double scale = static_cast<double>(settings.resolutionScale);
    for (const CellLayer& layer : cell.layers) {
        const std::string prefix = layer.name + ".";
        switch (layer.kind) {
        case LayerKind::Surface:
            for (const char* name : SURFACE_PIXEL_SIZES) {
                scaleNumber(parameters, prefix + name, scale);
            }
            break;
        case LayerKind::Fibres:
            for (const char* name : FIBRE_PIXEL_SIZES) {
                scaleNumber(parameters, prefix + name, scale);
            }
            break;
        case LayerKind::Volume: {
            const std::string step = prefix + "step_um";
            parameters.set(step, std::max(parameters.number(step),
                                          static_cast<double>(settings.volumeStepUm)));
            break;
        }
        }
    }
}

} // namespace marion
