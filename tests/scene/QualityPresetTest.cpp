#include <marion/core/Error.h>
#include <marion/data/CellData.h>
#include <marion/scene/QualityPreset.h>
#include <marion/scenes/CellScene.h>

#include <gtest/gtest.h>

#include <limits>
#include <memory>
#include <string>

namespace marion {
namespace {

// makeCellSchema reads only the layers' names and kinds.
CellData threeKinds() {
    CellData cell;
    cell.layers.push_back({"membrane", LayerKind::Surface, std::make_shared<Mesh>(), {}, {}, "m"});
    cell.layers.push_back(
        {"mitochondria", LayerKind::Fibres, {}, std::make_shared<FibreSet>(), {}, "f"});
    cell.layers.push_back({"dna",
                           LayerKind::Volume,
                           {},
                           {},
                           std::make_shared<Volume>(glm::ivec3(1), VoxelType::UInt8),
                           "v"});
    return cell;
}

TEST(QualityPresetTest, NamesRoundTripAndBadNamesSayTheChoices) {
    for (const QualityPreset preset :
         {QualityPreset::Low, QualityPreset::Medium, QualityPreset::High}) {
        EXPECT_EQ(parseQualityPreset(qualityPresetName(preset)), preset);
    }
    try {
        (void)parseQualityPreset("ultra");
        FAIL() << "no ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("low, medium or high"), std::string::npos);
        EXPECT_NE(std::string(e.what()).find("ultra"), std::string::npos);
    }
}

TEST(QualityPresetTest, PresetsAreOrderedFromCheapToAccurate) {
    const QualitySettings low = qualitySettings(QualityPreset::Low);
    const QualitySettings medium = qualitySettings(QualityPreset::Medium);
    const QualitySettings high = qualitySettings(QualityPreset::High);
    EXPECT_LE(low.resolutionScale, medium.resolutionScale);
    EXPECT_LE(medium.resolutionScale, high.resolutionScale);
    EXPECT_LE(low.aoSamples, medium.aoSamples);
    EXPECT_LE(medium.aoSamples, high.aoSamples);
    EXPECT_LE(low.dofSamples, medium.dofSamples);
    EXPECT_LE(medium.dofSamples, high.dofSamples);
    EXPECT_GE(low.volumeStepUm, medium.volumeStepUm);
    EXPECT_GE(medium.volumeStepUm, high.volumeStepUm);
    EXPECT_LE(low.jpegQuality, medium.jpegQuality);
    EXPECT_LE(medium.jpegQuality, high.jpegQuality);
    EXPECT_FLOAT_EQ(high.resolutionScale, 1.0f);
}

TEST(QualityPresetTest, ApplyingScalesPixelSizesAndSetsSamples) {
    const CellData cell = threeKinds();
    const auto schema = makeCellSchema(cell);
    ParameterSet parameters(schema);
    const double contour = parameters.number("membrane.contour_width");
    const double blur = parameters.number("mitochondria.blur_radius");
    QualitySettings settings;
    settings.resolutionScale = 0.5f;
    settings.aoSamples = 4;
    settings.dofSamples = 12;
    settings.volumeStepUm = 0.4f;
    applyQuality(settings, cell, parameters);
    EXPECT_DOUBLE_EQ(parameters.number("membrane.contour_width"), contour * 0.5);
    EXPECT_DOUBLE_EQ(parameters.number("mitochondria.blur_radius"), blur * 0.5);
    EXPECT_EQ(parameters.integer("effects.ao_samples"), 4);
    EXPECT_EQ(parameters.integer("effects.dof_samples"), 12);
    EXPECT_FLOAT_EQ(static_cast<float>(parameters.number("dna.step_um")), 0.4f);
}

TEST(QualityPresetTest, AVolumeStepIsNeverMadeFinerThanAsked) {
    const CellData cell = threeKinds();
    ParameterSet parameters(makeCellSchema(cell));
    parameters.set("dna.step_um", 1.5);
    QualitySettings settings;
    settings.volumeStepUm = 0.2f;
    applyQuality(settings, cell, parameters);
    EXPECT_DOUBLE_EQ(parameters.number("dna.step_um"), 1.5);
}

TEST(QualityPresetTest, AnInvalidScaleIsAConfigError) {
    const CellData cell = threeKinds();
    ParameterSet parameters(makeCellSchema(cell));
    const std::string before = parameters.canonical();
    for (const float scale : {0.0f, -1.0f, 1.5f, std::numeric_limits<float>::quiet_NaN()}) {
        QualitySettings settings;
        settings.resolutionScale = scale;
        EXPECT_THROW(applyQuality(settings, cell, parameters), ConfigError) << scale;
    }
    EXPECT_EQ(parameters.canonical(), before) << "a refused preset must change nothing";
}

} // namespace
} // namespace marion
