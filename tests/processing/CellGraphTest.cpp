// processCell over layers that refer to each other: a cell that bounds the
// others, objects picked by label, by seeds and by the layer they contain,
// and the hard cases (clipped to nothing, a one-voxel cell, absent labels).
#include "TestSupport.h"
#include "ZarrTestFiles.h"

#include <marion/codec/ImageCodec.h>
#include <marion/core/Error.h>
#include <marion/processing/CellProcessing.h>
#include <marion/processing/MeshMeasures.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>

namespace marion {
namespace {

constexpr int SIZE = 64; // voxels per side, 0.1 µm each
constexpr float VOXEL = 0.1f;

// A folder of 8-bit PNG slices with value(p) at every voxel centre p (µm).
void writeSlices(const std::filesystem::path& folder,
                 const std::function<std::uint8_t(glm::vec3)>& value) {
    std::filesystem::create_directories(folder);
    for (int z = 0; z < SIZE; ++z) {
        Image slice(SIZE, SIZE, PixelFormat::Gray8);
        for (int y = 0; y < SIZE; ++y) {
            for (int x = 0; x < SIZE; ++x) {
                slice.pixel(x, y)[0] = value(glm::vec3(x, y, z) * VOXEL);
            }
        }
        writeImageFile(folder / ("z" + std::to_string(z) + ".png"), slice.view());
    }
}

std::uint8_t inBall(glm::vec3 p, glm::vec3 centre, float radius, std::uint8_t on = 255) {
    return glm::distance(p, centre) <= radius ? on : 0;
}

class CellGraphTest : public ::testing::Test {
protected:
    test::ScratchDir scratch;

    Manifest manifest(const std::string& json) const {
        return parseManifest(json, scratch.path(), "cell.json");
    }
};

const glm::vec3 CENTRE(3.2f, 3.2f, 3.2f);

TEST_F(CellGraphTest, TheCellBoundsFibresAndVolumesAndDropsWhatLiesOutside) {
    writeSlices(scratch.path() / "ball", [](glm::vec3 p) { return inBall(p, CENTRE, 1.5f); });
    // A line through the ball's centre, 6 µm long, and one wholly outside.
    std::ofstream(scratch.path() / "line.txt") << "0.2 3.2 3.2\n6.2 3.2 3.2\n";
    std::ofstream(scratch.path() / "away.txt") << "0.2 0.2 0.2\n0.6 0.2 0.2\n";
    const std::string layers = R"("layers": [
        {"name": "cell", "kind": "surface", "source": {"slices": "ball"},
         "process": {"target_triangles": 4000}},
        {"name": "line", "kind": "fibres", "source": {"fibres": "line.txt"}},
        {"name": "away", "kind": "fibres", "source": {"fibres": "away.txt"}},
        {"name": "raw", "kind": "volume", "source": {"slices": "ball"}}])";
    const auto bounded = processCell(manifest(
        R"({"name": "c", "cell": "cell", "voxel_size_um": [0.1, 0.1, 0.1], )" + layers + "}"));
    const auto plain =
        processCell(manifest(R"({"name": "c", "voxel_size_um": [0.1, 0.1, 0.1], )" + layers + "}"));
    EXPECT_EQ(bounded->cell, "cell");
    EXPECT_NEAR(plain->find("line")->fibres->totalLength(), 6.0, 0.01);
    // Cut where it leaves the ball grown by 0.3 µm: 2 x 1.8 µm, to the
    // iso-surface's and the grid's resolution.
    EXPECT_NEAR(bounded->find("line")->fibres->totalLength(), 3.6, 0.25);
    // Wholly outside: an empty layer, not a failure.
    EXPECT_EQ(bounded->find("away")->fibres->vertexCount(), 0u);
    EXPECT_EQ(plain->find("away")->fibres->fibreCount(), 1u);
    // The raw volume is cropped to the ball and zero outside it.
    const Volume& raw = *bounded->find("raw")->volume;
    EXPECT_LT(raw.dims().x, 40);
    EXPECT_GT(raw.dims().x, 30);
    EXPECT_EQ(raw.valueAt(0, 0, 0), 0.0f);
    EXPECT_EQ(raw.valueAt(raw.dims().x / 2, raw.dims().y / 2, raw.dims().z / 2), 255.0f);
    EXPECT_EQ(plain->find("raw")->volume->dims(), glm::ivec3(SIZE));
}

TEST_F(CellGraphTest, ASurfacePartlyOutsideItsCellIsCutAlongIt) {
    writeSlices(scratch.path() / "ball", [](glm::vec3 p) { return inBall(p, CENTRE, 1.5f); });
    // A blob whose centre lies on the cell's grown bound: half in, half out.
    const glm::vec3 blobCentre = CENTRE + glm::vec3(1.8f, 0.0f, 0.0f);
    writeSlices(scratch.path() / "blob", [&](glm::vec3 p) { return inBall(p, blobCentre, 1.0f); });
    const std::string layers = R"("layers": [
        {"name": "cell", "kind": "surface", "source": {"slices": "ball"}},
        {"name": "blob", "kind": "surface", "source": {"slices": "blob"}}]})";
    const auto cut = processCell(
        manifest(R"({"name": "c", "cell": "cell", "voxel_size_um": [0.1, 0.1, 0.1], )" + layers));
    const auto whole =
        processCell(manifest(R"({"name": "c", "voxel_size_um": [0.1, 0.1, 0.1], )" + layers));
    const Mesh& blob = *cut->find("blob")->mesh;
    const MeshMeasures measures = measureMesh(blob);
    const double full = measureMesh(*whole->find("blob")->mesh).volumeUm3;
    EXPECT_TRUE(measures.watertight) << "cut along the bound, and closed";
    // The lens of the blob inside the grown cell is 40 % of the ball; the
    // smoothing takes more off a small lens with a sharp rim than a ball.
    EXPECT_GT(measures.volumeUm3, 0.1 * full);
    EXPECT_LT(measures.volumeUm3, 0.75 * full);
    float farthest = 0.0f;
    for (const glm::vec3& p : blob.positions) {
        farthest = std::max(farthest, glm::distance(p, CENTRE));
    }
    // Inside the cell grown by its 0.3 µm margin (and the blur's rounding).
    EXPECT_LT(farthest, 1.5f + 0.3f + 0.25f);
    EXPECT_GT(glm::distance(whole->find("blob")->mesh->bounds().max, CENTRE), 2.5f);
}

TEST_F(CellGraphTest, LabelsSeedsAndContainingPickOneCell) {
    // Two touching cells (labels 3 and 5) and their nuclei, as a label
    // volume and as one binary mask of both.
    const glm::vec3 a(2.0f, 3.2f, 3.2f), b(4.4f, 3.2f, 3.2f);
    const auto label = [&](glm::vec3 p) -> std::uint8_t {
        const float da = glm::distance(p, a), db = glm::distance(p, b);
        if (da > 1.5f && db > 1.5f) {
            return 0;
        }
        return da < db ? 3 : 5;
    };
    writeSlices(scratch.path() / "labels", label);
    writeSlices(scratch.path() / "cells",
                [&](glm::vec3 p) { return std::uint8_t(label(p) != 0 ? 255 : 0); });
    writeSlices(scratch.path() / "nuclei",
                [&](glm::vec3 p) { return std::uint8_t(inBall(p, a, 0.6f) | inBall(p, b, 0.5f)); });
    const auto cell =
        processCell(manifest(R"({"name": "c", "voxel_size_um": [0.1, 0.1, 0.1], "layers": [
        {"name": "three", "kind": "surface", "source": {"slices": "labels"}, "select": {"label": 3},
         "process": {"target_triangles": 0}},
        {"name": "nucleus", "kind": "surface", "source": {"slices": "nuclei"}, "select": "largest",
         "process": {"min_component_um3": 0.1}},
        {"name": "split", "kind": "surface", "source": {"slices": "cells"}, "seeds": "nucleus",
         "select": {"containing": "nucleus"}, "process": {"target_triangles": 0}},
        {"name": "merged", "kind": "surface", "source": {"slices": "cells"},
         "process": {"target_triangles": 0}},
        {"name": "nucleus-of-five", "kind": "surface", "source": {"slices": "nuclei"},
         "select": {"containing": "five"}, "process": {"min_component_um3": 0.1}},
        {"name": "five", "kind": "surface", "source": {"slices": "labels"}, "select": {"label": 5}}
    ]})"));
    const double three = measureMesh(*cell->find("three")->mesh).volumeUm3;
    const double split = measureMesh(*cell->find("split")->mesh).volumeUm3;
    const double merged = measureMesh(*cell->find("merged")->mesh).volumeUm3;
    // Cell 3's voxels: half the pair, about 0.56 of the merged volume here.
    EXPECT_NEAR(split, three, 0.08 * three);
    EXPECT_LT(split, 0.65 * merged);
    EXPECT_GT(split, 0.4 * merged);
    // The split cell is the one around the larger nucleus (at a).
    EXPECT_LT(glm::distance(cell->find("split")->mesh->bounds().centre(), a), 0.5f);
    // The reverse: the nucleus inside label 5.
    EXPECT_LT(glm::distance(cell->find("nucleus-of-five")->mesh->bounds().centre(), b), 0.2f);
}

TEST_F(CellGraphTest, HardCasesGiveEmptyLayersOrClearErrors) {
    // A one-voxel cell: its smoothed mask never reaches the iso-value, so
    // the cell is empty and everything it bounds is empty, with warnings.
    writeSlices(scratch.path() / "dot", [](glm::vec3 p) {
        return std::uint8_t(glm::distance(p, CENTRE) < 0.05f ? 255 : 0);
    });
    std::ofstream(scratch.path() / "line.txt") << "0.2 3.2 3.2\n6.2 3.2 3.2\n";
    const auto dot = processCell(
        manifest(R"({"name": "c", "cell": "cell", "voxel_size_um": [0.1, 0.1, 0.1], "layers": [
        {"name": "cell", "kind": "surface", "source": {"slices": "dot"}, "process": {"min_component_um3": 0}},
        {"name": "line", "kind": "fibres", "source": {"fibres": "line.txt"}},
        {"name": "raw", "kind": "volume", "source": {"slices": "dot"}}]})"));
    EXPECT_EQ(dot->find("line")->fibres->vertexCount(), 0u);
    EXPECT_EQ(dot->find("raw")->volume->voxelCount(), 1u);
    const std::string summary = summarizeCell(*dot);
    EXPECT_NE(summary.find("\"line\""), std::string::npos);

    // A label that is not in the volume names itself and the values there are.
    writeSlices(scratch.path() / "labels", [](glm::vec3 p) { return inBall(p, CENTRE, 1.0f, 4); });
    try {
        (void)processCell(manifest(R"({"name": "c", "voxel_size_um": [0.1, 0.1, 0.1], "layers": [
            {"name": "cell", "kind": "surface", "source": {"slices": "labels"}, "select": {"label": 9}}]})"));
        FAIL() << "an absent label was accepted";
    } catch (const LayerProcessingError& error) {
        EXPECT_EQ(error.layer(), "cell");
        EXPECT_NE(std::string(error.what()).find("label 9 does not occur"), std::string::npos)
            << error.what();
        EXPECT_NE(std::string(error.what()).find("0 to 4"), std::string::npos) << error.what();
    }

    // A seed outside the mask it splits is an error naming the seeds.
    writeSlices(scratch.path() / "seeds",
                [](glm::vec3 p) { return inBall(p, glm::vec3(0.5f), 0.3f); });
    try {
        (void)processCell(manifest(R"({"name": "c", "voxel_size_um": [0.1, 0.1, 0.1], "layers": [
            {"name": "seeds", "kind": "surface", "source": {"slices": "seeds"}, "process": {"min_component_um3": 0}},
            {"name": "cell", "kind": "surface", "source": {"slices": "labels"}, "seeds": "seeds"}]})"));
        FAIL() << "a seed outside the mask was accepted";
    } catch (const LayerProcessingError& error) {
        EXPECT_EQ(error.layer(), "cell");
        EXPECT_NE(std::string(error.what()).find("outside the mask"), std::string::npos)
            << error.what();
    }
}

TEST_F(CellGraphTest, ABoundsChangeReprocessesTheLayersInsideIt) {
    writeSlices(scratch.path() / "ball", [](glm::vec3 p) { return inBall(p, CENTRE, 1.5f); });
    std::ofstream(scratch.path() / "line.txt") << "0.2 3.2 3.2\n6.2 3.2 3.2\n";
    const std::string json =
        R"({"name": "c", "cell": "cell", "voxel_size_um": [0.1, 0.1, 0.1], "layers": [
        {"name": "cell", "kind": "surface", "source": {"slices": "ball"}},
        {"name": "line", "kind": "fibres", "source": {"fibres": "line.txt"}}]})";
    const Manifest before = manifest(json);
    const std::string lineKey = layerKey(before, before.layers[1]);
    writeSlices(scratch.path() / "ball", [](glm::vec3 p) { return inBall(p, CENTRE, 1.2f); });
    const Manifest after = manifest(json);
    EXPECT_NE(layerKey(after, after.layers[1]), lineKey)
        << "the line's file is unchanged, but its bound is not";
}

} // namespace
} // namespace marion

namespace marion {
namespace {

TEST_F(CellGraphTest, AManifestLevelPicksThePyramidLevelWithItsVoxelSize) {
    MARION_REQUIRE_ZARR_WRITER();
    test::writeZarr(scratch.path() / "stack.ome.zarr", {{"format", 2},
                                                        {"shape", {1, 6, 40, 36}},
                                                        {"axes", "czyx"},
                                                        {"compressor", "zstd"},
                                                        {"levels", 2},
                                                        {"scale", {1.0, 0.3, 0.1, 0.1}}});
    const auto json = [](const std::string& top, const std::string& level) {
        return R"({"name": "z", )" + top + R"( "layers": [{"name": "raw", "kind": "volume",
            "source": {"volume": "stack.ome.zarr")" +
               level + "}}]}";
    };
    const auto fine = processCell(manifest(json("", "")));
    const auto coarse = processCell(manifest(json("", R"(, "level": 1)")));
    EXPECT_EQ(fine->layers[0].volume->dims(), glm::ivec3(36, 40, 6));
    EXPECT_EQ(coarse->layers[0].volume->dims(), glm::ivec3(18, 20, 6));
    EXPECT_EQ(coarse->layers[0].volume->voxelSizeUm(), glm::vec3(0.2f, 0.2f, 0.3f));
    // A manifest's voxel size is level 0's: a coarser level scales it as the
    // file scales its levels.
    const auto stated =
        processCell(manifest(json(R"("voxel_size_um": [0.05, 0.05, 0.2],)", R"(, "level": 1)")));
    EXPECT_EQ(stated->layers[0].volume->voxelSizeUm(), glm::vec3(0.1f, 0.1f, 0.2f));
    // The level is part of the layer's identity.
    const Manifest a = manifest(json("", ""));
    const Manifest b = manifest(json("", R"(, "level": 1)"));
    EXPECT_NE(layerKey(a, a.layers[0]), layerKey(b, b.layers[0]));
    EXPECT_THROW((void)processCell(manifest(json("", R"(, "level": 5)"))), LayerProcessingError);
}

} // namespace
} // namespace marion
