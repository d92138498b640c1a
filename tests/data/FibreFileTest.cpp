#include "TestSupport.h"

#include <marion/core/Error.h>
#include <marion/data/FibreFile.h>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

namespace marion {
namespace {

using test::ScratchDir;

DataFileError dataFileError(const std::function<void()>& read) {
    try {
        read();
    } catch (const DataFileError& error) {
        return error;
    }
    ADD_FAILURE() << "expected a DataFileError";
    return {"", "", ""};
}

void expectError(const std::filesystem::path& file, const std::string& where,
                 const std::function<void()>& read) {
    const DataFileError error = dataFileError(read);
    EXPECT_EQ(error.file(), file.string());
    EXPECT_EQ(error.where(), where) << error.what();
    EXPECT_NE(std::string(error.what()).find(file.string()), std::string::npos);
}

std::string readBytes(const std::filesystem::path& file) {
    std::ifstream in(file, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
}

// Fibre f's ids, points and radii equal the expected ones exactly.
void expectFibre(const FibreSet& set, std::size_t f, std::uint32_t id,
                 const std::vector<glm::vec3>& points, const std::vector<float>& radii = {}) {
    SCOPED_TRACE("fibre " + std::to_string(f));
    ASSERT_LT(f, set.fibreCount());
    EXPECT_EQ(set.fibres()[f].id, id);
    EXPECT_EQ(set.fibrePoints(f), points);
    EXPECT_EQ(set.fibreRadii(f), radii);
}

void expectSameSets(const FibreSet& a, const FibreSet& b) {
    ASSERT_EQ(a.fibreCount(), b.fibreCount());
    EXPECT_EQ(a.hasRadii(), b.hasRadii());
    for (std::size_t f = 0; f < a.fibreCount(); ++f) {
        EXPECT_EQ(a.fibres()[f].id, b.fibres()[f].id) << f;
        EXPECT_EQ(a.fibres()[f].first, b.fibres()[f].first) << f;
        EXPECT_EQ(a.fibres()[f].count, b.fibres()[f].count) << f;
    }
    EXPECT_TRUE(a.points() == b.points());
    EXPECT_TRUE(a.radii() == b.radii());
}

const std::string VTK_HEAD = "# vtk DataFile Version 3.0\nlines\nASCII\nDATASET POLYDATA\n";

// ---------------------------------------------------------------- VTK

TEST(FibreFileTest, VtkLinesWithSharedPointsRadiiAndShortFibres) {
    ScratchDir dir;
    const auto file = dir.write("lines.vtk", VTK_HEAD + "POINTS 5 float\n"
                                                        "0 0 0 1 0 0 2 0 0\n"
                                                        "1 1 0 1 2 0\n"
                                                        "VERTICES 1 2\n"
                                                        "1 4\n"
                                                        "LINES 5 14\n"
                                                        "3 0 1 2\n"
                                                        "3 1 3 4\n"
                                                        "1 2\n"
                                                        "0\n"
                                                        "2 3 3\n"
                                                        "POINT_DATA 5\n"
                                                        "SCALARS Radius float 1\n"
                                                        "LOOKUP_TABLE default\n"
                                                        "0.5 0.5 0.25 1 2\n");
    const FibreSet set = readVtkFibres(file);
    ASSERT_EQ(set.fibreCount(), 5u);
    ASSERT_TRUE(set.hasRadii());
    EXPECT_EQ(set.vertexCount(), 9u);
    expectFibre(set, 0, 0, {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {0.5f, 0.5f, 0.25f});
    expectFibre(set, 1, 1, {{1, 0, 0}, {1, 1, 0}, {1, 2, 0}}, {0.5f, 1.0f, 2.0f});
    expectFibre(set, 2, 2, {{2, 0, 0}}, {0.25f});                 // one point, kept
    expectFibre(set, 3, 3, {}, {});                               // no point, kept
    expectFibre(set, 4, 4, {{1, 1, 0}, {1, 1, 0}}, {1.0f, 1.0f}); // repeated point, kept
}

TEST(FibreFileTest, VtkWidthGivesHalfRadiiAndRadiusWinsOverWidth) {
    ScratchDir dir;
    const std::string lines = "POINTS 2 float\n0 0 0 1 0 0\nLINES 1 3\n2 0 1\nPOINT_DATA 2\n";
    const auto width = dir.write("width.vtk", VTK_HEAD + lines +
                                                  "FIELD FieldData 2\n"
                                                  "names 1 2 int\n1 2\n"
                                                  "Width 1 2 double\n3 0.5\n");
    expectFibre(readVtkFibres(width), 0, 0, {{0, 0, 0}, {1, 0, 0}}, {1.5f, 0.25f});

    const auto both = dir.write("both.vtk", VTK_HEAD + lines +
                                                "SCALARS diameter float\n4 4\n" // no lookup table
                                                "SCALARS tube_radius double 1\n"
                                                "LOOKUP_TABLE default\n0.75 1.25\n");
    expectFibre(readVtkFibres(both), 0, 0, {{0, 0, 0}, {1, 0, 0}}, {0.75f, 1.25f});

    // A radius array with three components is not a radius per point.
    const auto vector = dir.write("vector.vtk", VTK_HEAD + lines +
                                                    "SCALARS radius float 3\n"
                                                    "LOOKUP_TABLE default\n1 1 1 2 2 2\n");
    EXPECT_FALSE(readVtkFibres(vector).hasRadii());
}

TEST(FibreFileTest, Vtk51CellLayoutAndFibreIdsFromCellData) {
    ScratchDir dir;
    const auto file = dir.write("modern.vtk", "# vtk DataFile Version 5.1\nvtk output\nASCII\n"
                                              "DATASET POLYDATA\n"
                                              "POINTS 4 float\n0 0 0 1 0 0 2 0 0 3 0 0\n"
                                              "VERTICES 2 1\nOFFSETS vtktypeint64\n0 1\n"
                                              "CONNECTIVITY vtktypeint64\n3\n"
                                              "LINES 3 5\nOFFSETS vtktypeint64\n0 2 5\n"
                                              "CONNECTIVITY vtktypeint64\n0 1 1 2 3\n"
                                              "CELL_DATA 3\n"
                                              "FIELD FieldData 1\n"
                                              "fibre_id 1 3 vtktypeint64\n99 7 4000000000\n"
                                              "METADATA\nINFORMATION 0\n\n");
    const FibreSet set = readFibres(file);
    ASSERT_EQ(set.fibreCount(), 2u);
    expectFibre(set, 0, 7, {{0, 0, 0}, {1, 0, 0}});
    expectFibre(set, 1, 4000000000u, {{1, 0, 0}, {2, 0, 0}, {3, 0, 0}});
}

TEST(FibreFileTest, VtkRoundTripIsExactInBothEncodings) {
    ScratchDir dir;
    FibreSet withRadii;
    const std::vector<glm::vec3> a = {
        {0.1f, 0.2f, 0.3f}, {0.1f, 0.2f, 0.3f}, {-1e30f, 7.0f, 1e-7f}};
    withRadii.addFibre(42, a, std::vector<float>{0.5f, 0.5f, 1.0f / 3.0f});
    withRadii.addFibre(7, std::vector<glm::vec3>{{1, 2, 3}}, std::vector<float>{0.0f});
    withRadii.addFibre(4000000000u, {}, {});
    withRadii.addFibre(0, std::vector<glm::vec3>{{3, 2, 1}, {0.3f, 0.2f, 0.1f}},
                       std::vector<float>{2.0f, 3.0f});
    FibreSet plain;
    plain.addFibre(5, a);
    plain.addFibre(5, std::vector<glm::vec3>{{9, 9, 9}});
    const FibreSet empty;
    const FibreSet* const sets[] = {&withRadii, &plain, &empty};
    for (const VtkEncoding encoding : {VtkEncoding::Ascii, VtkEncoding::Binary}) {
        for (const FibreSet* set : sets) {
            SCOPED_TRACE(encoding == VtkEncoding::Ascii ? "ascii" : "binary");
            const auto file = dir.path() / "round.vtk";
            writeVtkFibres(file, *set, encoding);
            expectSameSets(readVtkFibres(file), *set);
            EXPECT_FALSE(std::filesystem::exists(dir.path() / "round.vtk.partial"));
        }
    }
    writeVtkFibres(dir.path() / "default.vtk", plain);
    EXPECT_NE(readBytes(dir.path() / "default.vtk").find("BINARY\n"), std::string::npos);
}

TEST(FibreFileTest, VtkHugeCountsInATinyFileFailAtTheirLine) {
    ScratchDir dir;
    const std::string points = "POINTS 2 float\n0 0 0 1 0 0\n";
    const struct {
        const char* name;
        std::string text;
        const char* where;
    } cases[] = {
        {"points.vtk", VTK_HEAD + "POINTS 4000000000 float\n0 0 0\n", "line 5"},
        {"toomany.vtk", VTK_HEAD + "POINTS 9000000000 float\n0 0 0\n", "line 5"},
        {"lines.vtk", VTK_HEAD + points + "LINES 3 99999999999\n2 0 1\n", "line 7"},
        {"offsets.vtk", VTK_HEAD + points + "LINES 100000000 5\nOFFSETS vtktypeint64\n0 2\n",
         "line 8"},
        {"field.vtk", VTK_HEAD + points + "POINT_DATA 2\nFIELD f 1\nr 4000000000 2 float\n1 2\n",
         "line 9"},
        {"overflow.vtk",
         VTK_HEAD + points + "POINT_DATA 2\nFIELD f 1\nr 9223372036854775807 4 float\n1 2\n",
         "line 9"},
        {"fieldarrays.vtk", VTK_HEAD + points + "FIELD f 9223372036854775807\n", "line 7"},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.name);
        const auto file = dir.write(c.name, c.text);
        const DataFileError error = dataFileError([&] { (void)readVtkFibres(file); });
        EXPECT_EQ(error.file(), file.string());
        EXPECT_EQ(error.where(), c.where) << error.what();
    }
}

TEST(FibreFileTest, VtkBinaryTruncatedInsideItsDataFailsAtAByteOffset) {
    ScratchDir dir;
    FibreSet set;
    set.addFibre(3, std::vector<glm::vec3>{{1, 2, 3}, {4, 5, 6}, {7, 8, 9}},
                 std::vector<float>{1, 2, 3});
    set.addFibre(4, std::vector<glm::vec3>{{1, 1, 1}, {2, 2, 2}}, std::vector<float>{4, 5});
    const auto whole = dir.path() / "whole.vtk";
    writeVtkFibres(whole, set, VtkEncoding::Binary);
    const std::string bytes = readBytes(whole);
    const std::size_t pointsAt = bytes.find("float\n") + 6;
    const std::size_t cellsAt = bytes.find("\nLINES 2 7\n") + 11;
    const std::size_t idsAt = bytes.find("LOOKUP_TABLE default\n") + 21;
    const std::size_t radiiAt = bytes.rfind("LOOKUP_TABLE default\n") + 21;
    // 5 points of 12 bytes, 7 cell ints, 2 ids and 5 radii of 4 bytes each.
    const std::pair<std::size_t, std::size_t> inside[] = {{pointsAt, pointsAt + 60},
                                                          {cellsAt, cellsAt + 28},
                                                          {idsAt, idsAt + 8},
                                                          {radiiAt, radiiAt + 20}};
    for (const auto& [from, to] : inside) {
        for (std::size_t length = from; length < to; ++length) {
            const auto file = dir.write("cut.vtk", bytes.substr(0, length));
            const DataFileError error = dataFileError([&] { (void)readVtkFibres(file); });
            EXPECT_EQ(error.where().rfind("byte ", 0), 0u) << length << ": " << error.what();
        }
    }
}

TEST(FibreFileTest, VtkMalformedFilesNameTheirLine) {
    ScratchDir dir;
    const std::string points = "POINTS 2 float\n0 0 0 1 0 0\n";
    const std::string lines = "LINES 1 3\n2 0 1\n";
    const struct {
        const char* name;
        std::string text;
        const char* where;
    } cases[] = {
        {"empty.vtk", "", "line 1"},
        {"nan.vtk", VTK_HEAD + "POINTS 2 float\n0 0 0\n1 nan 0\n" + lines, "line 7"},
        {"index.vtk", VTK_HEAD + points + "LINES 1 3\n2 0 2\n", "line 8"},
        {"negative.vtk", VTK_HEAD + points + "LINES 1 3\n-2 0 1\n", "line 8"},
        {"before.vtk", VTK_HEAD + lines + points, "line 5"},
        {"radius.vtk", VTK_HEAD + points + lines + "POINT_DATA 2\nSCALARS radius float\n1\n-1\n",
         "line 12"},
        {"inf.vtk", VTK_HEAD + points + lines + "POINT_DATA 2\nSCALARS radius float\n1 inf\n",
         "line 11"},
        {"surface.vtk", VTK_HEAD + "POINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 2\n",
         "line 7"},
        {"ids.vtk", VTK_HEAD + points + lines + "CELL_DATA 1\nSCALARS fibre_id float\n1.5\n",
         "line 11"},
        {"celldata.vtk", VTK_HEAD + points + lines + "CELL_DATA 2\n", "line 9"},
        {"binarystrings.vtk",
         "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET POLYDATA\nFIELD f 1\nnames 1 1 string\n"
         "x\n",
         "byte 63"},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.name);
        const auto file = dir.write(c.name, c.text);
        expectError(file, c.where, [&] { (void)readVtkFibres(file); });
    }
    EXPECT_EQ(readVtkFibres(dir.write("header.vtk", VTK_HEAD)).fibreCount(), 0u);
    EXPECT_EQ(readVtkFibres(dir.write("nopoints.vtk", VTK_HEAD + "POINTS 0 float\n")).fibreCount(),
              0u);
}

TEST(FibreFileTest, VtkCrlfLineEndingsReadTheSame) {
    ScratchDir dir;
    std::string text = VTK_HEAD + "POINTS 3 float\n0 0 0 1 0 0 2 0 0\nLINES 2 5\n2 0 1\n1 2\n"
                                  "POINT_DATA 3\nSCALARS Width float 1\nLOOKUP_TABLE default\n"
                                  "2 4 6\n";
    const FibreSet unix = readVtkFibres(dir.write("unix.vtk", text));
    std::string crlf;
    for (const char c : text) {
        crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
    }
    const FibreSet windows = readVtkFibres(dir.write("windows.vtk", crlf));
    expectSameSets(windows, unix);
    expectFibre(windows, 0, 0, {{0, 0, 0}, {1, 0, 0}}, {1.0f, 2.0f});
}

TEST(FibreFileTest, MutatedFilesLoadOrFailWithDataFileError) {
    ScratchDir dir;
    FibreSet set;
    set.addFibre(9, std::vector<glm::vec3>{{1, 2, 3}, {4, 5, 6}, {7, 8, 9}},
                 std::vector<float>{1, 2, 3});
    set.addFibre(4, std::vector<glm::vec3>{{1, 1, 1}}, std::vector<float>{4});
    writeVtkFibres(dir.path() / "a.vtk", set, VtkEncoding::Ascii);
    writeVtkFibres(dir.path() / "b.vtk", set, VtkEncoding::Binary);
    const struct {
        const char* name;
        std::string bytes;
    } seeds[] = {
        {"a.vtk", readBytes(dir.path() / "a.vtk")},
        {"b.vtk", readBytes(dir.path() / "b.vtk")},
        {"m.vtk", "# vtk DataFile Version 5.1\nt\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n"
                  "0 0 0 1 0 0 2 0 0\nLINES 3 4\nOFFSETS vtktypeint64\n0 2 4\n"
                  "CONNECTIVITY vtktypeint64\n0 1 1 2\nPOINT_DATA 3\nFIELD f 1\n"
                  "Width 1 3 float\n1 2 3\n"},
        {"t.swc", "# neuron\n1 1 0 0 0 1 -1\n2 3 1 0 0 1 1\n3 3 2 0 0 1 2\n4 3 2 1 0 1 2\n"
                  "5 3 3 1 0 1 4\n"},
        {"t.txt", "0 0 0 1\n1 0 0 1\n\n2 2 2 0.5\n# c\n3 3 3 0.5\n"},
    };
    std::size_t loaded = 0;
    std::size_t refused = 0;
    for (const auto& seed : seeds) {
        std::uint64_t state = 0x2545f4914f6cdd1dull ^ std::hash<std::string>{}(seed.name);
        for (int trial = 0; trial < 250; ++trial) {
            const auto file = dir.write(seed.name, test::mutateBytes(seed.bytes, state));
            try {
                const FibreSet fibres = readFibres(file);
                std::size_t points = 0;
                for (const FibreRange& range : fibres.fibres()) {
                    EXPECT_EQ(range.first, points);
                    points += range.count;
                }
                EXPECT_EQ(points, fibres.vertexCount());
                EXPECT_EQ(fibres.radii().size(), fibres.hasRadii() ? points : 0u);
                ++loaded;
            } catch (const DataFileError& error) {
                EXPECT_EQ(error.file(), file.string());
                ++refused;
            }
        }
    }
    EXPECT_GT(loaded, 30u);
    EXPECT_GT(refused, 500u);
}

TEST(FibreFileTest, MitoGraphAndAllenSkeletonsLoad) {
    const struct {
        const char* relative;
        std::size_t points;
        std::size_t lines;
        std::size_t lineSize; // the LINES section's size: one count plus the indices per line
    } files[] = {
        {"mitograph-samples/020714_1_61_skeleton.vtk", 528, 29, 590},
        {"allen-hipsc-cell06/mito_seg_skeleton.vtk", 3136, 529, 4202},
        {"allen-hipsc-cell06/tub_seg_skeleton.vtk", 11624, 1770, 15412},
    };
    for (const auto& f : files) {
        SCOPED_TRACE(f.relative);
        MARION_REQUIRE_SHARED_DATA(path, f.relative);
        const FibreSet set = readFibres(path);
        EXPECT_EQ(set.fibreCount(), f.lines);
        // Junction points are shared between lines, so the set holds one
        // point per index, not one per POINTS entry.
        EXPECT_EQ(set.vertexCount(), f.lineSize - f.lines);
        EXPECT_GT(set.vertexCount(), f.points);
        EXPECT_FALSE(set.hasRadii());
        for (std::size_t i = 0; i < set.fibreCount(); ++i) {
            ASSERT_EQ(set.fibres()[i].id, i);
        }
        EXPECT_GT(set.totalLength(), 0.0);
    }
}

TEST(FibreFileTest, MitoGraphSkeletonIsInMicrometresInsideItsStack) {
    MARION_REQUIRE_SHARED_DATA(path, "mitograph-samples/020714_1_61_skeleton.vtk");
    const FibreSet set = readVtkFibres(path);
    // The 130 x 130 x 44 stack of 0.056 x 0.056 x 0.2 µm voxels.
    const Bounds bounds = set.bounds();
    EXPECT_GE(bounds.min.x, 0.0f);
    EXPECT_LE(bounds.max.x, 130 * 0.056f);
    EXPECT_LE(bounds.max.y, 130 * 0.056f);
    EXPECT_LE(bounds.max.z, 44 * 0.2f);
    // The first line, "73 3 457 ... 527 0": 73 points from point 3 to point 0.
    EXPECT_EQ(set.fibres()[0].count, 73u);
    EXPECT_EQ(set.fibrePoints(0).front(), glm::vec3(3.08f, 5.32f, 6.0f));
    EXPECT_EQ(set.fibrePoints(0).back(), glm::vec3(2.856f, 4.648f, 6.4f));
}

// ---------------------------------------------------------------- SWC

TEST(FibreFileTest, SwcTreeIsCutIntoUnbranchedSegmentsAtBranchPoints) {
    ScratchDir dir;
    const auto file = dir.write("neuron.swc", "# a small neuron, ids out of order\r\n"
                                              "5 3 3 1 0 0.5 4\r\n"
                                              "1 1 0 0 0 2.0 -1\r\n"
                                              "4 3 2 0 0 0.5 2\r\n"
                                              "\r\n"
                                              "2 3 1 0 0 1.0 1   # soma exit\r\n"
                                              "3 3 1 1 0 1.0 2\r\n"
                                              "6 3 3 -1 0 0.5 4\r\n"
                                              "7 3 2 2 0 0.5 3 extra columns\r\n"
                                              "10 1 9 9 9 1.5 -1\r\n");
    const FibreSet set = readFibres(file);
    ASSERT_EQ(set.fibreCount(), 6u);
    ASSERT_TRUE(set.hasRadii());
    // Root 1 -> 2, which branches to 4 (first in the file) and 3; 4 branches
    // to 5 and 6; 3 -> 7 is a leaf. Root 10 stands alone.
    expectFibre(set, 0, 0, {{0, 0, 0}, {1, 0, 0}}, {2.0f, 1.0f});
    expectFibre(set, 1, 1, {{1, 0, 0}, {2, 0, 0}}, {1.0f, 0.5f});
    expectFibre(set, 2, 2, {{2, 0, 0}, {3, 1, 0}}, {0.5f, 0.5f});
    expectFibre(set, 3, 3, {{2, 0, 0}, {3, -1, 0}}, {0.5f, 0.5f});
    expectFibre(set, 4, 4, {{1, 0, 0}, {1, 1, 0}, {2, 2, 0}}, {1.0f, 1.0f, 0.5f});
    expectFibre(set, 5, 5, {{9, 9, 9}}, {1.5f});
}

TEST(FibreFileTest, SwcRootWithSeveralChildrenAndADeepChain) {
    ScratchDir dir;
    std::string text = "1 1 0 0 0 1 -1\n2 3 0 0 1 1 1\n3 3 0 0 -1 1 1\n";
    // A 100 000-sample chain below sample 3: no recursion depth limit.
    for (int i = 4; i < 100004; ++i) {
        text += std::to_string(i) + " 3 " + std::to_string(i) + " 0 0 1 " + std::to_string(i - 1) +
                "\n";
    }
    const FibreSet set = readSwc(dir.write("deep.swc", text));
    ASSERT_EQ(set.fibreCount(), 2u);
    expectFibre(set, 0, 0, {{0, 0, 0}, {0, 0, 1}}, {1.0f, 1.0f});
    EXPECT_EQ(set.fibres()[1].count, 2u + 100000u);
    EXPECT_EQ(set.fibrePoints(1)[1], glm::vec3(0, 0, -1));
}

TEST(FibreFileTest, SwcMalformedFilesNameTheirLine) {
    ScratchDir dir;
    const struct {
        const char* name;
        std::string text;
        const char* where;
    } cases[] = {
        {"missing.swc", "1 1 0 0 0 1 -1\n2 1 0 0 0 1 7\n", "line 2"},
        {"duplicate.swc", "1 1 0 0 0 1 -1\n# c\n1 1 0 0 0 1 -1\n", "line 3"},
        {"cycle.swc", "1 1 0 0 0 1 -1\n2 1 0 0 0 1 3\n3 1 0 0 0 1 2\n4 1 0 0 0 1 3\n", "line 2"},
        {"self.swc", "1 1 0 0 0 1 1\n", "line 1"},
        {"nan.swc", "1 1 0 nan 0 1 -1\n", "line 1"},
        {"columns.swc", "1 1 0 0 0 1\n", "line 1"},
        {"radius.swc", "\n\n1 1 0 0 0 -1 -1\n", "line 3"},
        {"parent.swc", "1 1 0 0 0 1 -2\n", "line 1"},
        {"id.swc", "1.5 1 0 0 0 1 -1\n", "line 1"},
        {"negative.swc", "-3 1 0 0 0 1 -1\n", "line 1"},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.name);
        const auto file = dir.write(c.name, c.text);
        expectError(file, c.where, [&] { (void)readSwc(file); });
    }
    const DataFileError duplicate =
        dataFileError([&] { (void)readSwc(dir.path() / "duplicate.swc"); });
    EXPECT_NE(duplicate.why().find("line 1"), std::string::npos) << duplicate.what();
    EXPECT_EQ(readSwc(dir.write("empty.swc", "")).fibreCount(), 0u);
    EXPECT_EQ(readSwc(dir.write("comments.swc", "# only\n# comments\n")).fibreCount(), 0u);
}

// ---------------------------------------------------------------- text

TEST(FibreFileTest, TextFibresAreSeparatedByBlankLines) {
    ScratchDir dir;
    const auto file = dir.write("fibres.txt", "# x y z radius\n"
                                              "0 0 0 0.5\r\n"
                                              "1 0 0 0.5\r\n"
                                              "1 0 0 0.5\r\n"
                                              "\r\n"
                                              "\n"
                                              "# a comment does not end a fibre\n"
                                              "5 5 5 1\n"
                                              " \t \n"
                                              "2 2 2 0\n"
                                              "# nor here\n"
                                              "3 3 3 0   # trailing comment\n");
    const FibreSet set = readFibres(file);
    ASSERT_EQ(set.fibreCount(), 3u);
    expectFibre(set, 0, 0, {{0, 0, 0}, {1, 0, 0}, {1, 0, 0}}, {0.5f, 0.5f, 0.5f});
    expectFibre(set, 1, 1, {{5, 5, 5}}, {1.0f});
    expectFibre(set, 2, 2, {{2, 2, 2}, {3, 3, 3}}, {0.0f, 0.0f});

    const FibreSet plain = readFibres(dir.write("plain.xyz", "1 2 3\n4 5 6\n\n\n\n7 8 9"));
    ASSERT_EQ(plain.fibreCount(), 2u);
    EXPECT_FALSE(plain.hasRadii());
    expectFibre(plain, 1, 1, {{7, 8, 9}});
    EXPECT_EQ(readFibreText(dir.write("empty.txt", "")).fibreCount(), 0u);
    EXPECT_EQ(readFibreText(dir.write("blank.txt", "\n\n# c\n\n")).fibreCount(), 0u);
}

TEST(FibreFileTest, TextMalformedLinesAreNamed) {
    ScratchDir dir;
    const struct {
        const char* name;
        std::string text;
        const char* where;
    } cases[] = {
        {"mixed.txt", "0 0 0 1\n1 1 1 1\n\n2 2 2\n", "line 4"},
        {"five.txt", "0 0 0 1 2\n", "line 1"},
        {"two.txt", "0 0\n", "line 1"},
        {"nan.txt", "0 0 0\n0 NaN 0\n", "line 2"},
        {"inf.txt", "0 0 0\n0 0 infinity\n", "line 2"},
        {"word.txt", "0 0 0\n0 0 zero\n", "line 2"},
        {"negative.txt", "0 0 0 -0.5\n", "line 1"},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.name);
        const auto file = dir.write(c.name, c.text);
        expectError(file, c.where, [&] { (void)readFibreText(file); });
    }
}

TEST(FibreFileTest, TextRoundTripIsExactExceptIdsAndEmptyFibres) {
    ScratchDir dir;
    FibreSet set;
    set.addFibre(0, std::vector<glm::vec3>{{0.1f, 1.0f / 3.0f, -2.5e-8f}, {1e30f, -0.0f, 7.0f}},
                 std::vector<float>{0.2f, 3.0f});
    set.addFibre(1, std::vector<glm::vec3>{{1, 1, 1}}, std::vector<float>{0.0f});
    set.addFibre(2, std::vector<glm::vec3>{{5, 5, 5}, {5, 5, 5}}, std::vector<float>{1, 1});
    const auto file = dir.path() / "round.txt";
    writeFibreText(file, set);
    expectSameSets(readFibreText(file), set);
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "round.txt.partial"));

    // Ids are not kept and a fibre without points cannot be written.
    FibreSet sparse;
    sparse.addFibre(10, std::vector<glm::vec3>{{1, 2, 3}});
    sparse.addFibre(11, {});
    sparse.addFibre(12, std::vector<glm::vec3>{{4, 5, 6}, {7, 8, 9}});
    writeFibreText(file, sparse);
    const FibreSet back = readFibreText(file);
    ASSERT_EQ(back.fibreCount(), 2u);
    expectFibre(back, 0, 0, {{1, 2, 3}});
    expectFibre(back, 1, 1, {{4, 5, 6}, {7, 8, 9}});
}

TEST(FibreFileTest, ReadFibresPicksTheReaderByExtension) {
    ScratchDir dir;
    const auto obj = dir.write("lines.obj", "v 0 0 0\n");
    expectError(obj, "file name", [&] { (void)readFibres(obj); });
    EXPECT_EQ(readFibres(dir.write("a.SWC", "1 1 0 0 0 1 -1\n")).fibreCount(), 1u);
    EXPECT_EQ(readFibres(dir.write("b.Txt", "1 1 1\n")).fibreCount(), 1u);
    EXPECT_EQ(readFibres(dir.write("c.VTK", VTK_HEAD)).fibreCount(), 0u);
    EXPECT_THROW((void)readFibres(dir.path() / "absent.swc"), IoError);
}

} // namespace
} // namespace marion
