#include <marion/core/Error.h>
#include <marion/data/BuiltinCell.h>
#include <marion/data/Volume.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

namespace marion {
namespace {

TEST(BuiltinCellTest, HasTheFourNamedLayersAndADnaVolume) {
    const BuiltinCell cell = makeBuiltinCell();
    ASSERT_EQ(cell.manifest.layers.size(), 5u);
    const char* names[] = {"membrane", "nucleus", "mitochondria", "microtubules", "dna"};
    const LayerKind kinds[] = {LayerKind::Surface, LayerKind::Surface, LayerKind::Fibres,
                               LayerKind::Fibres, LayerKind::Volume};
    for (std::size_t i = 0; i < 5; ++i) {
        EXPECT_EQ(cell.manifest.layers[i].name, names[i]);
        EXPECT_EQ(cell.manifest.layers[i].kind, kinds[i]);
        EXPECT_EQ(cell.manifest.layers[i].source.kind, SourceKind::Memory);
        EXPECT_FALSE(cell.manifest.layers[i].source.memoryKey.empty());
    }
}

TEST(BuiltinCellTest, GeometryIsAPlausibleHipscCell) {
    const BuiltinCellGeometry g = makeBuiltinCell().geometry;
    EXPECT_NEAR(2.0f * g.membraneRadiiUm.x, 20.0f, 2.5f) << "about 20 µm across";
    EXPECT_NEAR(2.0f * g.nucleusRadiiUm.x, 10.0f, 1.5f) << "about 10 µm across";
    EXPECT_GT(glm::length(g.nucleusCentreUm - g.centreUm), 1.0f) << "the nucleus is off-centre";
    EXPECT_GE(g.mitochondria, 200) << "a few hundred mitochondria";
    EXPECT_LE(g.mitochondria, 600);
    EXPECT_GT(g.microtubules, 100);
    EXPECT_GT(glm::length(g.centrosomeUm - g.nucleusCentreUm), g.nucleusRadiiUm.y * 0.9f)
        << "the centrosome sits beside the nucleus";
    EXPECT_GT(g.mitochondriaLengthUm / g.mitochondria, 1.0);
}

TEST(BuiltinCellTest, ChannelsAreMadeOnceLazilyAndDeterministically) {
    const BuiltinCellOptions small{.sizeScale = 0.4f};
    const BuiltinCell a = makeBuiltinCell(small);
    const BuiltinCell b = makeBuiltinCell(small);
    const auto first = a.manifest.layers[2].source.generate();
    EXPECT_EQ(a.manifest.layers[2].source.generate(), first) << "generated once";
    EXPECT_EQ(a.manifest.layers[0].source.generate()->dims(), first->dims())
        << "one grid for all channels";
    const auto again = b.manifest.layers[2].source.generate();
    ASSERT_EQ(again->voxelCount(), first->voxelCount());
    EXPECT_TRUE(first->voxels<std::uint8_t>() == again->voxels<std::uint8_t>())
        << "the same seed gives the same voxels";
    EXPECT_EQ(first->voxelSizeUm(), glm::vec3(0.1f));
    EXPECT_EQ(first->name(), "mitochondria");
    const BuiltinCell other = makeBuiltinCell({.seed = 7, .sizeScale = 0.4f});
    EXPECT_FALSE(other.manifest.layers[2].source.generate()->voxels<std::uint8_t>() ==
                 first->voxels<std::uint8_t>());
    EXPECT_NE(other.manifest.layers[2].source.memoryKey, a.manifest.layers[2].source.memoryKey);
}

TEST(BuiltinCellTest, ChannelsLookLikeConfocalData) {
    const BuiltinCell cell = makeBuiltinCell({.sizeScale = 0.4f});
    const auto nucleus = cell.manifest.layers[1].source.generate();
    const auto membrane = cell.manifest.layers[0].source.generate();
    const auto sample = [](const Volume& v, glm::vec3 um) {
        const glm::ivec3 i = glm::ivec3(glm::round((um - v.originUm()) / v.voxelSizeUm()));
        return v.valueAt(i.x, i.y, i.z);
    };
    const BuiltinCellGeometry& g = cell.geometry;
    EXPECT_GT(sample(*nucleus, g.nucleusCentreUm), 120.0f);
    EXPECT_LT(sample(*nucleus, g.centreUm + glm::vec3(g.membraneRadiiUm.x * 1.2f, 0, 0)), 50.0f);
    EXPECT_GT(sample(*membrane, g.centrosomeUm), 90.0f) << "the cytoplasm is bright";
    const ValueRange range = membrane->valueRange();
    EXPECT_GT(range.max, 120.0);
    EXPECT_LT(range.min, 20.0);
    // Noise: neighbouring background voxels differ.
    int differing = 0;
    for (int x = 0; x < 20; ++x) {
        differing += membrane->valueAt(x, 0, 0) != membrane->valueAt(x + 1, 0, 0) ? 1 : 0;
    }
    EXPECT_GT(differing, 5);
}

TEST(BuiltinCellTest, BadOptionsAreConfigErrors) {
    EXPECT_THROW((void)makeBuiltinCell({.voxelSizeUm = 0.0f}), ConfigError);
    EXPECT_THROW((void)makeBuiltinCell({.sizeScale = -1.0f}), ConfigError);
    EXPECT_THROW((void)makeBuiltinCell({.voxelSizeUm = 0.005f}), ConfigError);
}

} // namespace
} // namespace marion
