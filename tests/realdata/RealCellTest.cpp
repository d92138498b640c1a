// Real cells as they come out of the microscope (../shared/data): cell06's
// bright plate of slices 35-37 must not become mitochondria outside the
// cell, and one cell of Allen's 30-cell label field must come out as
// exactly its voxels, with its nucleus inside it. Skipped, saying so, when
// the shared data is absent.
#include "TestSupport.h"

#include <marion/data/FibreFile.h>
#include <marion/data/VolumeFile.h>
#include <marion/processing/CellBound.h>
#include <marion/processing/CellProcessing.h>
#include <marion/processing/MeshMeasures.h>
#include <marion/processing/Segmentation.h>

#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <glm/vec2.hpp>
#include <glm/vector_relational.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

namespace marion {
namespace {

// Whether points lie inside a closed mesh, by the parity of a ray along +x
// against the triangles binned over (y, z): independent of the grid fill
// that CellBound uses.
class MeshInside {
public:
    explicit MeshInside(const Mesh& mesh)
        : mMesh(mesh)
        , mBounds(mesh.bounds()) {
        const glm::vec3 size = mBounds.max - mBounds.min;
        mCells =
            glm::ivec2(std::max(1, int(size.y / CELL)) + 1, std::max(1, int(size.z / CELL)) + 1);
        mBins.resize(std::size_t(mCells.x) * std::size_t(mCells.y));
        for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
            glm::vec3 lo(1e30f), hi(-1e30f);
            for (int k = 0; k < 3; ++k) {
                const glm::vec3 p = mesh.positions[mesh.indices[t + std::size_t(k)]];
                lo = glm::min(lo, p);
                hi = glm::max(hi, p);
            }
            const glm::ivec2 a = cell(lo), b = cell(hi);
            for (int j = a.y; j <= b.y; ++j) {
                for (int i = a.x; i <= b.x; ++i) {
                    mBins[std::size_t(i) + std::size_t(j) * std::size_t(mCells.x)].push_back(t);
                }
            }
        }
    }

    [[nodiscard]] bool contains(glm::vec3 p) const {
        if (glm::any(glm::lessThan(p, mBounds.min)) || glm::any(glm::greaterThan(p, mBounds.max))) {
            return false;
        }
        const glm::ivec2 c = cell(p);
        int hits = 0;
        const glm::dvec3 o(p);
        // A slightly tilted ray never grazes a shared edge exactly.
        const glm::dvec3 dir = glm::normalize(glm::dvec3(1.0, 1.3e-7, 0.7e-7));
        for (const std::size_t t :
             mBins[std::size_t(c.x) + std::size_t(c.y) * std::size_t(mCells.x)]) {
            const glm::dvec3 v0(mMesh.positions[mMesh.indices[t]]);
            const glm::dvec3 v1(mMesh.positions[mMesh.indices[t + 1]]);
            const glm::dvec3 v2(mMesh.positions[mMesh.indices[t + 2]]);
            // Möller-Trumbore.
            const glm::dvec3 e1 = v1 - v0, e2 = v2 - v0;
            const glm::dvec3 q = glm::cross(dir, e2);
            const double det = glm::dot(e1, q);
            if (std::abs(det) < 1e-18) {
                continue;
            }
            const glm::dvec3 s = o - v0;
            const double u = glm::dot(s, q) / det;
            const glm::dvec3 r = glm::cross(s, e1);
            const double v = glm::dot(dir, r) / det;
            const double dist = glm::dot(e2, r) / det;
            hits += u >= 0.0 && v >= 0.0 && u + v <= 1.0 && dist > 0.0 ? 1 : 0;
        }
        return hits % 2 == 1;
    }

private:
    static constexpr float CELL = 0.5f;
    [[nodiscard]] glm::ivec2 cell(glm::vec3 p) const {
        return glm::clamp(
            glm::ivec2(
                glm::floor((glm::vec2(p.y, p.z) - glm::vec2(mBounds.min.y, mBounds.min.z)) / CELL)),
            glm::ivec2(0), mCells - 1);
    }
    const Mesh& mMesh;
    Bounds mBounds;
    glm::ivec2 mCells{1};
    std::vector<std::vector<std::size_t>> mBins;
};

// The fraction of the fibres' length whose segment midpoints lie outside.
double lengthOutside(const FibreSet& fibres, const MeshInside& inside) {
    double outside = 0.0, total = 0.0;
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        const auto points = fibres.fibrePoints(f);
        for (std::size_t k = 1; k < points.size(); ++k) {
            const double length = double(glm::distance(points[k - 1], points[k]));
            total += length;
            outside += inside.contains(0.5f * (points[k - 1] + points[k])) ? 0.0 : length;
        }
    }
    return total > 0.0 ? outside / total : 0.0;
}

// The longest straight run of a fibre inside the plate slices (z 34.5 to
// 37.5 at 0.29 µm): chord length of a run of points there whose chord is at
// least nine tenths of its arc.
double longestStraightRunInThePlate(const FibreSet& fibres) {
    double longest = 0.0;
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        const auto points = fibres.fibrePoints(f);
        std::size_t start = 0;
        double arc = 0.0;
        for (std::size_t k = 0; k <= points.size(); ++k) {
            const bool in =
                k < points.size() && points[k].z > 34.5f * 0.29f && points[k].z < 37.5f * 0.29f;
            if (in && k > start) {
                arc += double(glm::distance(points[k - 1], points[k]));
            }
            if (!in) {
                if (k > start + 1) {
                    const double chord = double(glm::distance(points[start], points[k - 1]));
                    if (chord >= 0.9 * arc) {
                        longest = std::max(longest, chord);
                    }
                }
                start = k + 1;
                arc = 0.0;
            }
        }
    }
    return longest;
}

std::string cell06Manifest(const std::filesystem::path& folder, const std::string& top,
                           const std::string& mitochondriaProcess = "") {
    const std::string stack = (folder / "cell06.ome.tif").string();
    return R"({"name": "cell06", )" + top + R"( "voxel_size_um": [0.0541, 0.0541, 0.29], "layers": [
        {"name": "membrane", "kind": "surface", "source": {"volume": ")" +
           stack + R"(", "channel": 0}},
        {"name": "mitochondria", "kind": "fibres", "source": {"volume": ")" +
           stack + R"(", "channel": 2})" + mitochondriaProcess + R"(},
        {"name": "microtubules", "kind": "fibres", "source": {"fibres": ")" +
           (folder / "tub_seg_skeleton.vtk").string() + R"(", "units": "voxel"}}]})";
}

TEST(RealCellTest, Cell06KeepsItsOrganellesInsideTheMembraneAndNoPlateLines) {
    MARION_REQUIRE_SHARED_DATA(folder, "allen-hipsc-cell06");
    // As it was: no bound, no tubeness. The plate thins into long straight
    // lines, many of them outside the cell (the premise of the test).
    const auto before = processCell(parseManifest(
        cell06Manifest(folder, "", R"(, "process": {"tubeness_um": 0})"), folder, "cell06.json"));
    // Bounded as a user would: the default 0.3 µm margin, which forgives a
    // stray out of the membrane of up to 0.6 µm (with no such limit, 2.4 %
    // of the mitochondria's length would lie outside; bench/README.md).
    const auto after = processCell(
        parseManifest(cell06Manifest(folder, R"("cell": "membrane",)"), folder, "cell06.json"));
    const MeshInside inside(*after->find("membrane")->mesh);
    const double mitoBefore = lengthOutside(*before->find("mitochondria")->fibres, inside);
    const double mitoAfter = lengthOutside(*after->find("mitochondria")->fibres, inside);
    const double tubesBefore = lengthOutside(*before->find("microtubules")->fibres, inside);
    const double tubesAfter = lengthOutside(*after->find("microtubules")->fibres, inside);
    const double plateBefore = longestStraightRunInThePlate(*before->find("mitochondria")->fibres);
    const double plateAfter = longestStraightRunInThePlate(*after->find("mitochondria")->fibres);
    std::cout << "[cell06] outside the membrane: mitochondria " << 100.0 * mitoBefore << " % -> "
              << 100.0 * mitoAfter << " % (of "
              << after->find("mitochondria")->fibres->totalLength() << " µm), microtubules "
              << 100.0 * tubesBefore << " % -> " << 100.0 * tubesAfter
              << " %; longest straight run in the plate " << plateBefore << " -> " << plateAfter
              << " µm\n";
    ASSERT_GT(mitoBefore, 0.1);
    ASSERT_GT(plateBefore, 5.0);
    EXPECT_LE(mitoAfter, 0.02);
    EXPECT_LE(tubesAfter, 0.02);
    EXPECT_LT(plateAfter, 3.0);
    // Clipping keeps what is inside: most of the mitochondria stay.
    EXPECT_GT(after->find("mitochondria")->fibres->totalLength(), 600.0);
}

TEST(RealCellTest, OneCellOfTheLabelFieldIsExactlyItsVoxelsWithItsNucleusInside) {
    MARION_REQUIRE_SHARED_DATA(cells, "allen-aicsimage-labels/input_1_cellWholeIndex.tiff");
    MARION_REQUIRE_SHARED_DATA(nuclei, "allen-aicsimage-labels/input_2_nucWholeIndex.tiff");
    // Allen's hiPSC pipeline: 0.108 µm pixels, 0.29 µm slices (the files
    // carry no size). Cells 3 (small), 13 and 21 (the largest).
    // Each cell three ways: its label; the binary mask of all 30 cells
    // split by the seeded watershed from the nuclei and the region holding
    // its nucleus picked (the paper's membrane segmentation); and its
    // nucleus by label, kept within the labelled cell.
    std::string layers;
    for (const int label : {3, 13, 21}) {
        const std::string n = std::to_string(label);
        layers += std::string(layers.empty() ? "" : ",") + R"(
            {"name": "cell)" +
                  n + R"(", "kind": "surface", "source": {"volume": ")" + cells.string() +
                  R"("}, "select": {"label": )" + n + R"(}, "process": {"target_triangles": 0}},
            {"name": "nucleus)" +
                  n + R"(", "kind": "surface", "source": {"volume": ")" + nuclei.string() +
                  R"("}, "select": {"label": )" + n + R"(}, "within": "cell)" + n +
                  R"(", "process": {"threshold": 0}},
            {"name": "split)" +
                  n + R"(", "kind": "surface", "source": {"volume": ")" + cells.string() +
                  R"("}, "seeds": "nucleus)" + n + R"(", "select": {"containing": "nucleus)" + n +
                  R"("}, "process": {"threshold": 0, "target_triangles": 0}})";
        if (label != 21) {
            // The watershed over the whole field takes 8 s a cell here.
            layers.erase(layers.rfind(",\n            {\"name\": \"split"));
        }
    }
    const auto cell = processCell(parseManifest(
        R"({"name": "field", "voxel_size_um": [0.108, 0.108, 0.29], "layers": [)" + layers + "]}",
        cells.parent_path(), "field.json"));
    Volume labels = readVolumeChannel(cells);
    labels.setVoxelSizeUm({0.108f, 0.108f, 0.29f});
    for (const int label : {3, 13, 21}) {
        const std::string n = std::to_string(label);
        std::size_t voxels = 0;
        (void)labelMask(labels, std::uint32_t(label), &voxels);
        const double truth = double(voxels) * 0.108 * 0.108 * 0.29;
        const Mesh& surface = *cell->find("cell" + n)->mesh;
        const double volume = measureMesh(surface).volumeUm3;
        const Mesh& nucleus = *cell->find("nucleus" + n)->mesh;
        std::cout << "[labels] cell " << n << ": " << volume << " µm³ against " << truth
                  << " µm³ of voxels; nucleus " << measureMesh(nucleus).volumeUm3 << " µm³\n";
        EXPECT_NEAR(volume, truth, 0.02 * truth) << "cell " << n;
        // Split from the merged field by its nucleus: the same cell, within
        // 2 % (the watershed's border between touching cells is not quite
        // the segmentation's; bench/README.md has the Dice per cell).
        if (label == 21) {
            const double split = measureMesh(*cell->find("split" + n)->mesh).volumeUm3;
            std::cout << "[labels] cell " << n << " split by seeds: " << split << " µm³\n";
            // Nucleus 21 touches nuclei 22, 23 and 25: as one mask they
            // would be one seed, and their cells one region; the seeds are
            // the objects of the nucleus labels instead.
            EXPECT_NEAR(split, truth, 0.02 * truth) << "cell " << n;
        }
        ASSERT_GT(nucleus.vertexCount(), 0u) << "cell " << n;
        const MeshInside inside(surface);
        std::size_t in = 0;
        for (std::size_t v = 0; v < nucleus.vertexCount(); ++v) {
            in += inside.contains(nucleus.positions[v]) ? 1u : 0u;
        }
        // Allen's nucleus 21 has 2.3 % of its voxels outside cell 21, on
        // its surface: 12 % of its vertices.
        EXPECT_GT(double(in), 0.8 * double(nucleus.vertexCount())) << "nucleus of cell " << n;
        EXPECT_TRUE(inside.contains(solidCentroid(nucleus))) << "nucleus of cell " << n;
    }
}

} // namespace
} // namespace marion
