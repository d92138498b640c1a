#include "TestSupport.h"

#include <marion/core/Error.h>
#include <marion/data/MeshFile.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <vector>

namespace marion {
namespace {

using test::ScratchDir;

// The DataFileError `read` throws; a test failure when it throws none.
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

std::vector<std::uint32_t> indicesOf(const Mesh& mesh) {
    return mesh.indices.toVector();
}

// Binary data for hand-written files, in either byte order.
class Bytes {
public:
    explicit Bytes(bool bigEndian)
        : mBig(bigEndian) {}
    template <class T> Bytes& put(T value) {
        char raw[sizeof(T)];
        std::memcpy(raw, &value, sizeof(T));
        if (mBig == (std::endian::native == std::endian::little)) {
            std::reverse(raw, raw + sizeof(T));
        }
        mData.append(raw, sizeof(T));
        return *this;
    }
    Bytes& text(const std::string& text) {
        mData += text;
        return *this;
    }
    [[nodiscard]] const std::string& data() const noexcept { return mData; }

private:
    bool mBig;
    std::string mData;
};

// ---------------------------------------------------------------- OBJ

TEST(MeshFileTest, ObjNegativeIndicesAndNormalsGiveOneVertexPerPositionNormalPair) {
    ScratchDir dir;
    const auto file = dir.write("corner.obj", "# two faces sharing positions, two normals\n"
                                              "o thing\nmtllib thing.mtl\n"
                                              "v 0 0 0\n"
                                              "v 1 0 0 1.0\n"         // w column
                                              "v 1 1 0 0.5 0.5 0.5\n" // colour columns
                                              "v 0 1 0\n"
                                              "vn 0 0 1\nvn 0 0 -1\nvt 0 0\n"
                                              "usemtl red\ns 1\n"
                                              "f -4//-2 -3//-2 -2//-2 -1//-2\n"
                                              "g back\n"
                                              "f 1//2 3//2 2//2\n");
    const Mesh mesh = readObj(file);
    ASSERT_EQ(mesh.vertexCount(), 7u);
    ASSERT_EQ(mesh.normals.size(), 7u);
    EXPECT_EQ(indicesOf(mesh), (std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3, 4, 5, 6}));
    EXPECT_EQ(mesh.positions[2], glm::vec3(1, 1, 0));
    EXPECT_EQ(mesh.positions[4], glm::vec3(0, 0, 0));
    EXPECT_EQ(mesh.positions[5], glm::vec3(1, 1, 0));
    EXPECT_EQ(mesh.positions[6], glm::vec3(1, 0, 0));
    for (std::size_t v = 0; v < 4; ++v) {
        EXPECT_EQ(mesh.normals[v], glm::vec3(0, 0, 1)) << v;
    }
    for (std::size_t v = 4; v < 7; ++v) {
        EXPECT_EQ(mesh.normals[v], glm::vec3(0, 0, -1)) << v;
    }
    EXPECT_NO_THROW(mesh.validate());
}

TEST(MeshFileTest, ObjWithoutNormalsKeepsThePositionsAsInTheFile) {
    ScratchDir dir;
    // CRLF endings, a line continued with '\', v/vt references, an unused
    // vertex, lines and points ignored, a trailing comment.
    const auto file = dir.write("plain.obj", "v 0 0 0\r\nv 2 0 0\r\nv 2 2 0\r\nv 0 2 0\r\n"
                                             "v 9 9 9\r\nvt 0 0\r\nvt 1 1\r\n"
                                             "f 1/1 2/2 \\\r\n  3/1 4/2 # a quad\r\n"
                                             "l 1 2\r\np 3\r\n");
    const Mesh mesh = readObj(file);
    EXPECT_EQ(mesh.vertexCount(), 5u);
    EXPECT_TRUE(mesh.normals.empty());
    EXPECT_EQ(indicesOf(mesh), (std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3}));
    EXPECT_EQ(mesh.positions[4], glm::vec3(9, 9, 9));
}

TEST(MeshFileTest, ObjFacesThatMixNormalsAndNoneDropTheNormals) {
    ScratchDir dir;
    const auto file =
        dir.write("mixed.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\nf 3 2 1\n");
    const Mesh mesh = readObj(file);
    EXPECT_EQ(mesh.vertexCount(), 3u);
    EXPECT_TRUE(mesh.normals.empty());
    EXPECT_EQ(indicesOf(mesh), (std::vector<std::uint32_t>{0, 1, 2, 2, 1, 0}));
}

TEST(MeshFileTest, ObjEmptyOrCommentOnlyFileIsAnEmptyMesh) {
    ScratchDir dir;
    EXPECT_EQ(readObj(dir.write("empty.obj", "")).vertexCount(), 0u);
    const Mesh comments = readObj(dir.write("comments.obj", "# nothing\n\n   \n"));
    EXPECT_EQ(comments.vertexCount(), 0u);
    EXPECT_EQ(comments.triangleCount(), 0u);
}

TEST(MeshFileTest, ObjErrorsNameTheFileAndLine) {
    ScratchDir dir;
    const std::string triangle = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    const struct {
        const char* name;
        std::string text;
        const char* where;
    } cases[] = {
        {"zero.obj", triangle + "f 0 1 2\n", "line 4"},
        {"range.obj", triangle + "f 1 2 3\nf 1 2 4\n", "line 5"},
        {"relative.obj", triangle + "f -1 -2 -4\n", "line 4"},
        {"normal.obj", triangle + "vn 0 0 1\nf 1//1 2//1 3//2\n", "line 5"},
        {"texcoord.obj", triangle + "f 1/1 2 3\n", "line 4"},
        {"malformed.obj", "v 0 0 0\nv 1 0x 0\n", "line 2"},
        {"nan.obj", "v 0 0 0\nv nan 0 0\n", "line 2"},
        {"inf.obj", "v 0 0 0\nv 1 -inf 0\n", "line 2"},
        {"huge.obj", "v 0 1e39 0\n", "line 1"},
        {"short.obj", "v 0 0\n", "line 1"},
        {"face.obj", triangle + "f 1 2\n", "line 4"},
        {"parts.obj", triangle + "f 1/1/1/1 2 3\n", "line 4"},
        {"unknown.obj", triangle + "\nfoo 1 2 3\n", "line 5"},
        {"index.obj", triangle + "f 1 2 3.5\n", "line 4"},
        {"binary.obj",
         std::string("\x7f"
                     "ELF\x01\x02",
                     6),
         "line 1"},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.name);
        const auto file = dir.write(c.name, c.text);
        expectError(file, c.where, [&] { (void)readObj(file); });
    }
}

TEST(MeshFileTest, ObjUnderflowingCoordinatesReadAsZero) {
    ScratchDir dir;
    const Mesh mesh = readObj(dir.write("tiny.obj", "v 1e-60 -1e-60 +2.5\n"));
    ASSERT_EQ(mesh.vertexCount(), 1u);
    EXPECT_EQ(mesh.positions[0], glm::vec3(0.0f, 0.0f, 2.5f));
}

// ---------------------------------------------------------------- PLY

TEST(MeshFileTest, PlyWithExtraElementsPropertiesAndAQuadLoads) {
    ScratchDir dir;
    const auto file = dir.write("extra.ply", "ply\r\n"
                                             "format ascii 1.0\r\n"
                                             "comment made by hand\r\n"
                                             "obj_info nothing\r\n"
                                             "element vertex 4\r\n"
                                             "property float32 x\r\n"
                                             "property uchar red\r\n"
                                             "property double y\r\n"
                                             "property short z\r\n"
                                             "property list uchar float texcoord\r\n"
                                             "element face 2\r\n"
                                             "property int flags\r\n"
                                             "property list uint8 int32 vertex_index\r\n"
                                             "element edge 1\r\n"
                                             "property int vertex1\r\n"
                                             "property int vertex2\r\n"
                                             "element material 1\r\n"
                                             "property list uchar uchar name\r\n"
                                             "end_header\r\n"
                                             "0.5 255 0 0 2 0.1 0.2\r\n"
                                             "1 0 0 -3 0\r\n"
                                             "1 1 1.25e1 7 1 0\r\n"
                                             "0 7 1 +2 0\r\n"
                                             "9 4 0 1 2 3\r\n"
                                             "0 3 3 2 1\r\n"
                                             "0 1\r\n"
                                             "3 65 66 67\r\n");
    const Mesh mesh = readPly(file);
    ASSERT_EQ(mesh.vertexCount(), 4u);
    EXPECT_TRUE(mesh.normals.empty());
    EXPECT_EQ(mesh.positions[0], glm::vec3(0.5f, 0.0f, 0.0f));
    EXPECT_EQ(mesh.positions[1], glm::vec3(1.0f, 0.0f, -3.0f));
    EXPECT_EQ(mesh.positions[2], glm::vec3(1.0f, 12.5f, 7.0f));
    EXPECT_EQ(mesh.positions[3], glm::vec3(0.0f, 1.0f, 2.0f));
    EXPECT_EQ(indicesOf(mesh), (std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3, 3, 2, 1}));
}

TEST(MeshFileTest, PlyBinaryBothByteOrdersAndEveryNumericType) {
    ScratchDir dir;
    for (const bool big : {false, true}) {
        SCOPED_TRACE(big ? "big endian" : "little endian");
        Bytes bytes(big);
        bytes.text(std::string("ply\nformat ") +
                   (big ? "binary_big_endian" : "binary_little_endian") +
                   " 1.0\n"
                   "element vertex 3\n"
                   "property double x\nproperty int16 y\nproperty uint z\n"
                   "property char skip1\nproperty ushort skip2\nproperty int64 skip3\n"
                   "property float nx\nproperty float ny\nproperty float nz\n"
                   "element face 1\n"
                   "property list ushort uint16 vertex_indices\n"
                   "end_header\n");
        for (int v = 0; v < 3; ++v) {
            bytes.put(0.25 * v).put(std::int16_t(-v)).put(std::uint32_t(40000 + v));
            bytes.put(std::int8_t(-1)).put(std::uint16_t(9)).put(std::int64_t(-5));
            bytes.put(0.0f).put(0.0f).put(1.0f);
        }
        bytes.put(std::uint16_t(3)).put(std::uint16_t(2)).put(std::uint16_t(0));
        bytes.put(std::uint16_t(1));
        const auto file = dir.write(big ? "big.ply" : "little.ply", bytes.data());
        const Mesh mesh = readPly(file);
        ASSERT_EQ(mesh.vertexCount(), 3u);
        ASSERT_EQ(mesh.normals.size(), 3u);
        EXPECT_EQ(mesh.positions[2], glm::vec3(0.5f, -2.0f, 40002.0f));
        EXPECT_EQ(mesh.normals[1], glm::vec3(0.0f, 0.0f, 1.0f));
        EXPECT_EQ(indicesOf(mesh), (std::vector<std::uint32_t>{2, 0, 1}));
    }
}

TEST(MeshFileTest, PlyRoundTripIsExact) {
    ScratchDir dir;
    Mesh withNormals = makeIcosphere(2, 3.7f);
    withNormals.positions[5] = {1e-30f, -123456.789f, 3.0e30f};
    Mesh without = makeIcosphere(1);
    without.normals.clear();
    for (const Mesh* mesh : {&withNormals, &without}) {
        const auto file = dir.path() / "round.ply";
        writePly(file, *mesh);
        const Mesh back = readPly(file);
        EXPECT_TRUE(back.positions == mesh->positions);
        EXPECT_TRUE(back.normals == mesh->normals);
        EXPECT_TRUE(back.indices == mesh->indices);
        EXPECT_FALSE(std::filesystem::exists(dir.path() / "round.ply.partial"));
    }
    // An empty mesh too.
    const auto file = dir.path() / "empty.ply";
    writePly(file, Mesh{});
    EXPECT_EQ(readPly(file).vertexCount(), 0u);
}

TEST(MeshFileTest, PlyWriteRejectsAnInvalidMesh) {
    ScratchDir dir;
    Mesh mesh = makeIcosphere(0);
    mesh.indices.push_back(0);
    EXPECT_THROW(writePly(dir.path() / "bad.ply", mesh), DataError);
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "bad.ply"));
}

TEST(MeshFileTest, PlyHeaderOnlyIsEmptyWithZeroCountsAndTruncatedOtherwise) {
    ScratchDir dir;
    const std::string header = "ply\nformat binary_little_endian 1.0\nelement vertex 0\n"
                               "property float x\nproperty float y\nproperty float z\n"
                               "element face 0\nproperty list uchar int vertex_indices\n"
                               "end_header\n";
    const Mesh empty = readPly(dir.write("zero.ply", header));
    EXPECT_EQ(empty.vertexCount(), 0u);
    EXPECT_EQ(empty.triangleCount(), 0u);

    std::string declared = header;
    declared.replace(declared.find("vertex 0"), 8, "vertex 3");
    const auto file = dir.write("declared.ply", declared);
    expectError(file, "line 3", [&] { (void)readPly(file); });
}

TEST(MeshFileTest, PlyHugeCountsInATinyFileFailBeforeAllocating) {
    ScratchDir dir;
    const struct {
        const char* name;
        std::string text;
        const char* where;
    } cases[] = {
        {"vertices.ply",
         "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
         "property float y\nproperty float z\nend_header\n\x01\x02",
         "line 3"},
        {"max.ply",
         "ply\nformat ascii 1.0\nelement face 9223372036854775807\n"
         "property list uchar int vertex_indices\nend_header\n3 0 1 2\n",
         "line 3"},
        {"sum.ply",
         "ply\nformat binary_big_endian 1.0\nelement a 10\nproperty double v\n"
         "element b 10\nproperty double v\nend_header\n" +
             std::string(120, '\0'),
         "line 5"},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.name);
        const auto file = dir.write(c.name, c.text);
        const DataFileError error = dataFileError([&] { (void)readPly(file); });
        EXPECT_EQ(error.where(), c.where) << error.what();
        EXPECT_NE(error.why().find("bytes"), std::string::npos) << error.what();
    }
    // A binary list whose length runs past the end of the file.
    Bytes bytes(false);
    bytes.text("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
               "property float y\nproperty float z\nelement face 1\n"
               "property list uint uint vertex_indices\nend_header\n");
    const std::size_t listAt = bytes.data().size() + 36;
    for (int i = 0; i < 9; ++i) {
        bytes.put(0.0f);
    }
    bytes.put(std::uint32_t{0xffffffffu}).put(std::uint32_t{0});
    const auto file = dir.write("list.ply", bytes.data());
    const DataFileError error = dataFileError([&] { (void)readPly(file); });
    EXPECT_EQ(error.where(), "byte " + std::to_string(listAt + 4)) << error.what();
}

TEST(MeshFileTest, PlyElementWithoutPropertiesTakesNoTimeHoweverMany) {
    ScratchDir dir;
    const Mesh mesh = readPly(dir.write("hollow.ply", "ply\nformat ascii 1.0\n"
                                                      "element nothing 9223372036854775807\n"
                                                      "end_header\n"));
    EXPECT_EQ(mesh.vertexCount(), 0u);
}

TEST(MeshFileTest, PlyEveryTruncationOfABinaryFileIsAnError) {
    ScratchDir dir;
    const auto whole = dir.path() / "whole.ply";
    writePly(whole, makeIcosphere(0));
    std::string bytes;
    {
        std::ifstream in(whole, std::ios::binary);
        bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    // Cut short of the smallest body the header allows (12 vertices of 24
    // bytes with normals, 20 faces of at least their list length), the header is refused
    // by line before anything is read; past it, reading stops at a byte.
    const std::size_t body = bytes.find("end_header\n") + 11;
    const std::size_t smallest = body + std::size_t{12 * 24 + 20 * 1};
    for (std::size_t length = 0; length < bytes.size(); ++length) {
        const auto file = dir.write("cut.ply", bytes.substr(0, length));
        const DataFileError error = dataFileError([&] { (void)readPly(file); });
        EXPECT_EQ(error.where().rfind(length >= smallest ? "byte " : "line ", 0), 0u)
            << length << ": " << error.what();
    }
}

TEST(MeshFileTest, PlyNonFiniteAndOutOfRangeValuesAreErrors) {
    ScratchDir dir;
    const std::string ascii = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
                              "property float y\nproperty float z\nelement face 1\n"
                              "property list uchar int vertex_indices\nend_header\n";
    const auto nan = dir.write("nan.ply", ascii + "0 0 0\n0 nan 0\n3 0 1 1\n");
    expectError(nan, "line 11", [&] { (void)readPly(nan); });
    const auto index = dir.write("index.ply", ascii + "0 0 0\n0 1 0\n3 0 1 2\n");
    expectError(index, "line 12", [&] { (void)readPly(index); });
    const auto negative = dir.write("negative.ply", ascii + "0 0 0\n0 1 0\n3 0 -1 1\n");
    expectError(negative, "line 12", [&] { (void)readPly(negative); });
    const auto small = dir.write("small.ply", ascii + "0 0 0\n0 1 0\n2 0 1\n");
    expectError(small, "line 12", [&] { (void)readPly(small); });

    Bytes bytes(false);
    bytes.text("ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty double x\n"
               "property double y\nproperty double z\nend_header\n");
    const std::size_t yAt = bytes.data().size() + 8;
    bytes.put(1.0).put(std::numeric_limits<double>::infinity()).put(0.0);
    const auto inf = dir.write("inf.ply", bytes.data());
    expectError(inf, "byte " + std::to_string(yAt), [&] { (void)readPly(inf); });

    Bytes wide(false);
    wide.text("ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty double x\n"
              "property double y\nproperty double z\nend_header\n");
    const std::size_t zAt = wide.data().size() + 16;
    wide.put(1.0).put(2.0).put(1e300); // finite as a double, not as a float
    const auto huge = dir.write("huge.ply", wide.data());
    expectError(huge, "byte " + std::to_string(zAt), [&] { (void)readPly(huge); });
}

TEST(MeshFileTest, PlyHeaderErrors) {
    ScratchDir dir;
    const struct {
        const char* name;
        std::string text;
        const char* where;
    } cases[] = {
        {"empty.ply", "", "line 1"},
        {"magic.ply", "plx\nformat ascii 1.0\nend_header\n", "line 1"},
        {"format.ply", "ply\nformat ascii 2.0\nend_header\n", "line 2"},
        {"noformat.ply", "ply\nelement vertex 0\nend_header\n", "line 3"},
        {"type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty half x\nend_header\n",
         "line 4"},
        {"noend.ply", "ply\nformat ascii 1.0\nelement vertex 0\n", "line 4"},
        {"nox.ply",
         "ply\nformat ascii 1.0\nelement vertex 1\nproperty float y\nproperty float z\n"
         "end_header\n1 2\n",
         "line 3"},
        {"orphan.ply", "ply\nformat ascii 1.0\nproperty float x\nend_header\n", "line 3"},
        {"twice.ply", "ply\nformat ascii 1.0\nelement vertex 0\nelement vertex 0\nend_header\n",
         "line 4"},
        {"floatcount.ply",
         "ply\nformat ascii 1.0\nelement face 0\nproperty list float int vertex_indices\n"
         "end_header\n",
         "line 4"},
        {"unknown.ply", "ply\nformat ascii 1.0\nbogus line\nend_header\n", "line 3"},
        {"binarynox.ply",
         "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float y\n"
         "end_header\n\1\2\3\4",
         "line 3"},
        {"listx.ply",
         "ply\nformat binary_big_endian 1.0\nelement vertex 0\nproperty list uchar float x\n"
         "property float y\nproperty float z\nend_header\n",
         "line 3"},
        {"nolist.ply",
         "ply\nformat binary_little_endian 1.0\nelement face 0\nproperty int vertex_indices\n"
         "end_header\n",
         "line 3"},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.name);
        const auto file = dir.write(c.name, c.text);
        expectError(file, c.where, [&] { (void)readPly(file); });
    }
}

// ---------------------------------------------------------------- VTK

TEST(MeshFileTest, VtkPolygonsAndStripsWithNormalsAndSkippedAttributes) {
    ScratchDir dir;
    const auto file = dir.write("surface.vtk", "# vtk DataFile Version 4.2\n"
                                               "a surface\n"
                                               "ASCII\n"
                                               "DATASET POLYDATA\n"
                                               "FIELD FieldData 1\n"
                                               "TIME 1 1 double\n"
                                               "7.5\n"
                                               "POINTS 6 double\n"
                                               "0 0 0 1 0 0 1 1 0\n"
                                               "0 1 0 2 0 0 2 1 0\n"
                                               "POLYGONS 1 5\n"
                                               "4 0 1 2 3\n"
                                               "TRIANGLE_STRIPS 1 5\n"
                                               "4 1 4 2 5\n"
                                               "CELL_DATA 2\n"
                                               "SCALARS region int\n"
                                               "LOOKUP_TABLE default\n"
                                               "1 2\n"
                                               "POINT_DATA 6\n"
                                               "SCALARS scalars float 2\n"
                                               "LOOKUP_TABLE default\n"
                                               "0 0 1 1 2 2 3 3 nan nan 5 5\n"
                                               "COLOR_SCALARS rgb 3\n"
                                               "1 0 0 1 0 0 1 0 0 1 0 0 1 0 0 1 0 0\n"
                                               "NORMALS Normals float\n"
                                               "0 0 1 0 0 1 0 0 1 0 0 1 0 0 1 0 0 -1\n"
                                               "TEXTURE_COORDINATES uv 2 float\n"
                                               "0 0 1 0 1 1 0 1 2 0 2 1\n"
                                               "FIELD more 1\n"
                                               "labels 1 6 int\n"
                                               "1 2 3 4 5 6\n"
                                               "METADATA\n"
                                               "INFORMATION 0\n"
                                               "\n");
    const Mesh mesh = readVtkMesh(file);
    ASSERT_EQ(mesh.vertexCount(), 6u);
    ASSERT_EQ(mesh.normals.size(), 6u);
    EXPECT_EQ(mesh.normals[5], glm::vec3(0, 0, -1));
    EXPECT_EQ(mesh.positions[4], glm::vec3(2, 0, 0));
    // The quad as a fan, then the strip with its odd triangle turned.
    EXPECT_EQ(indicesOf(mesh), (std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3, 1, 4, 2, 2, 4, 5}));
    EXPECT_NO_THROW(mesh.validate());
}

TEST(MeshFileTest, VtkBinaryAndVersion51CellLayoutsGiveTheSameMesh) {
    ScratchDir dir;
    // A big-endian legacy BINARY file with legacy cells...
    Bytes legacy(true);
    legacy.text("# vtk DataFile Version 3.0\nbinary\nBINARY\nDATASET POLYDATA\nPOINTS 4 float\n");
    for (const float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 1.f, 1.f, 0.f, 0.f, 1.f, 0.f}) {
        legacy.put(v);
    }
    legacy.text("\nPOLYGONS 2 8\n");
    for (const std::int32_t v : {3, 0, 1, 2, 3, 0, 2, 3}) {
        legacy.put(v);
    }
    legacy.text("\nPOINT_DATA 4\nSCALARS s double 1\nLOOKUP_TABLE default\n");
    for (int i = 0; i < 4; ++i) {
        legacy.put(double(i));
    }
    legacy.text("\n");
    // ...and a 5.1 file with OFFSETS / CONNECTIVITY, both ASCII and binary.
    const std::string modernAscii = "# vtk DataFile Version 5.1\nmodern\nASCII\nDATASET POLYDATA\n"
                                    "POINTS 4 float\n0 0 0 1 0 0 1 1 0 0 1 0\n"
                                    "POLYGONS 3 6\nOFFSETS vtktypeint64\n0 3 6\n"
                                    "CONNECTIVITY vtktypeint64\n0 1 2 0 2 3\n";
    Bytes modern(true);
    modern.text("# vtk DataFile Version 5.1\nmodern\nBINARY\nDATASET POLYDATA\n"
                "POINTS 4 double\n");
    for (const double v : {0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.}) {
        modern.put(v);
    }
    modern.text("\nPOLYGONS 3 6\nOFFSETS vtktypeint64\n");
    for (const std::int64_t v : {0, 3, 6}) {
        modern.put(v);
    }
    modern.text("\nCONNECTIVITY vtktypeint32\n");
    for (const std::int32_t v : {0, 1, 2, 0, 2, 3}) {
        modern.put(v);
    }
    modern.text("\n");
    for (const auto& [name, text] :
         {std::pair{"legacy.vtk", legacy.data()}, std::pair{"modern.vtk", modernAscii},
          std::pair{"modernb.vtk", modern.data()}}) {
        SCOPED_TRACE(name);
        const Mesh mesh = readMesh(dir.write(name, text));
        ASSERT_EQ(mesh.vertexCount(), 4u);
        EXPECT_EQ(mesh.positions[2], glm::vec3(1, 1, 0));
        EXPECT_EQ(indicesOf(mesh), (std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3}));
    }
}

TEST(MeshFileTest, VtkMeshErrors) {
    ScratchDir dir;
    const std::string head = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\n";
    const std::string points = "POINTS 3 float\n0 0 0 1 0 0 0 1 0\n";
    const struct {
        const char* name;
        std::string text;
        const char* where;
    } cases[] = {
        {"empty.vtk", "", "line 1"},
        {"version.vtk", "# vtk DataFile Version 1.0\nt\nASCII\nDATASET POLYDATA\n", "line 1"},
        {"encoding.vtk", "# vtk DataFile Version 3.0\nt\nUTF8\nDATASET POLYDATA\n", "line 3"},
        {"dataset.vtk", "# vtk DataFile Version 3.0\nt\nASCII\nDATASET STRUCTURED_POINTS\n",
         "line 4"},
        {"lines.vtk", head + points + "LINES 1 4\n3 0 1 2\n", "line 7"},
        {"index.vtk", head + points + "POLYGONS 1 4\n3 0 1 3\n", "line 8"},
        {"count.vtk", head + points + "POLYGONS 1 3\n2 0 1\n", "line 8"},
        {"size.vtk", head + points + "POLYGONS 1 5\n3 0 1 2 2\n", "line 7"},
        {"nan.vtk", head + "POINTS 3 float\n0 0 0\n1 inf 0\n0 1 0\n", "line 7"},
        {"range.vtk", head + "POINTS 1 double\n0 0 1e300\n", "line 6"},
        {"pointdata.vtk", head + points + "POINT_DATA 4\n", "line 7"},
        {"keyword.vtk", head + points + "POLYGON 1 4\n3 0 1 2\n", "line 7"},
        {"normals.vtk", head + points + "POINT_DATA 3\nNORMALS n float\n0 0 1 0 0 1 0 nan 1\n",
         "line 9"},
        {"offsets.vtk",
         head + points +
             "POLYGONS 3 6\nOFFSETS vtktypeint64\n0 4 3\nCONNECTIVITY vtktypeint64\n"
             "0 1 2 0 1 2\n",
         "line 9"},
        {"huge.vtk", head + "POINTS 4000000000 float\n0 0 0\n", "line 5"},
        {"cells.vtk", head + points + "POLYGONS 99999999999 99999999999\n3 0 1 2\n", "line 7"},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.name);
        const auto file = dir.write(c.name, c.text);
        expectError(file, c.where, [&] { (void)readVtkMesh(file); });
    }
    const auto headerOnly = dir.write("header.vtk", head);
    EXPECT_EQ(readVtkMesh(headerOnly).vertexCount(), 0u);
}

TEST(MeshFileTest, VtkBinaryTruncationsInsideTheDataAreErrorsAtAByteOffset) {
    ScratchDir dir;
    Bytes bytes(true);
    bytes.text("# vtk DataFile Version 3.0\nb\nBINARY\nDATASET POLYDATA\nPOINTS 3 float\n");
    const std::size_t pointsAt = bytes.data().size();
    for (int i = 0; i < 9; ++i) {
        bytes.put(float(i));
    }
    bytes.text("\nPOLYGONS 1 4\n");
    const std::size_t cellsAt = bytes.data().size();
    for (const std::int32_t v : {3, 0, 1, 2}) {
        bytes.put(v);
    }
    ASSERT_EQ(readVtkMesh(dir.write("whole.vtk", bytes.data())).triangleCount(), 1u);
    for (std::size_t length = pointsAt; length < bytes.data().size(); ++length) {
        if (length >= pointsAt + 36 && length < cellsAt) {
            continue; // between the sections: the file simply has no polygons
        }
        const auto file = dir.write("cut.vtk", bytes.data().substr(0, length));
        const DataFileError error = dataFileError([&] { (void)readVtkMesh(file); });
        EXPECT_EQ(error.where().rfind("byte ", 0), 0u) << length << ": " << error.what();
    }
}

TEST(MeshFileTest, MutatedFilesLoadOrFailWithDataFileError) {
    ScratchDir dir;
    Mesh sphere = makeIcosphere(1);
    const auto binary = dir.path() / "sphere.ply";
    writePly(binary, sphere);
    std::string plyBinary;
    {
        std::ifstream in(binary, std::ios::binary);
        plyBinary.assign(std::istreambuf_iterator<char>(in), {});
    }
    Bytes vtkBinary(true);
    vtkBinary.text("# vtk DataFile Version 3.0\nb\nBINARY\nDATASET POLYDATA\nPOINTS 4 float\n");
    for (int i = 0; i < 12; ++i) {
        vtkBinary.put(float(i % 3));
    }
    vtkBinary.text("\nTRIANGLE_STRIPS 1 5\n");
    for (const std::int32_t v : {4, 0, 1, 2, 3}) {
        vtkBinary.put(v);
    }
    vtkBinary.text("\nPOINT_DATA 4\nNORMALS n float\n");
    for (int i = 0; i < 12; ++i) {
        vtkBinary.put(1.0f);
    }
    const struct {
        const char* name;
        std::string bytes;
    } seeds[] = {
        {"m.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\n"
                  "f 1/1/1 2/1/1 3/1/1 4/1/1\nf -1//1 -2//1 -3//1\n"},
        {"m.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                  "property float z\nproperty list uchar float extra\nelement face 1\n"
                  "property list uchar int vertex_indices\nend_header\n0 0 0 1 5\n1 0 0 0\n"
                  "0 1 0 2 1 2\n3 0 1 2\n"},
        {"b.ply", plyBinary},
        {"m.vtk", "# vtk DataFile Version 5.1\nt\nASCII\nDATASET POLYDATA\nPOINTS 4 float\n"
                  "0 0 0 1 0 0 1 1 0 0 1 0\nPOLYGONS 2 4\nOFFSETS vtktypeint64\n0 4\n"
                  "CONNECTIVITY vtktypeint64\n0 1 2 3\nPOINT_DATA 4\nSCALARS s float 1\n"
                  "LOOKUP_TABLE default\n1 2 3 4\nFIELD f 1\na 2 4 double\n1 2 3 4 5 6 7 8\n"},
        {"b.vtk", vtkBinary.data()},
    };
    std::size_t loaded = 0;
    std::size_t refused = 0;
    for (const auto& seed : seeds) {
        std::uint64_t state = 0x9e3779b97f4a7c15ull ^ std::hash<std::string>{}(seed.name);
        for (int trial = 0; trial < 250; ++trial) {
            const auto file = dir.write(seed.name, test::mutateBytes(seed.bytes, state));
            try {
                const Mesh mesh = readMesh(file);
                mesh.validate(); // whatever loads is a valid mesh
                ++loaded;
            } catch (const DataFileError& error) {
                EXPECT_EQ(error.file(), file.string());
                ++refused;
            }
        }
    }
    // Both outcomes occur, so the mutations are neither all fatal nor all harmless.
    EXPECT_GT(loaded, 30u);
    EXPECT_GT(refused, 500u);
}

// ---------------------------------------------------------------- dispatch, real data

TEST(MeshFileTest, ReadMeshPicksTheReaderByExtensionInAnyCase) {
    ScratchDir dir;
    const std::string obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    EXPECT_EQ(readMesh(dir.write("a.OBJ", obj)).triangleCount(), 1u);
    const auto ply = dir.path() / "b.Ply";
    writePly(ply, makeIcosphere(0));
    EXPECT_EQ(readMesh(ply).triangleCount(), 20u);
    const auto stl = dir.write("c.stl", obj);
    expectError(stl, "file name", [&] { (void)readMesh(stl); });
    EXPECT_THROW((void)readMesh(dir.path() / "absent.obj"), IoError);
}

TEST(MeshFileTest, MitoGraphSurfacesLoad) {
    MARION_REQUIRE_SHARED_DATA(surface, "mitograph-samples/020714_1_61_surface.vtk");
    const Mesh mesh = readMesh(surface);
    EXPECT_EQ(mesh.vertexCount(), 10988u);
    EXPECT_EQ(mesh.triangleCount(), 21992u);
    EXPECT_EQ(mesh.normals.size(), 10988u);
    EXPECT_NO_THROW(mesh.validate());
    // MitoGraph writes µm: the 130 x 130 x 44 stack of 0.056 x 0.056 x 0.2 µm voxels.
    const Bounds bounds = mesh.bounds();
    EXPECT_GT(bounds.min.x, 0.0f);
    EXPECT_LT(bounds.max.x, 130 * 0.056f);
    EXPECT_LT(bounds.max.z, 44 * 0.2f);

    MARION_REQUIRE_SHARED_DATA(second, "mitograph-samples/123002002001_surface.vtk");
    const Mesh other = readVtkMesh(second);
    EXPECT_EQ(other.vertexCount(), 14860u);
    EXPECT_EQ(other.triangleCount(), 29760u);
    EXPECT_NO_THROW(other.validate());
}

TEST(MeshFileTest, AllenObjMeshesLoad) {
    MARION_REQUIRE_SHARED_DATA(cell, "allen-hipsc-cell06/mesh/cell.obj");
    const Mesh coarse = readMesh(cell);
    // Every v is used with the vn of the same number, so no vertex splits.
    EXPECT_EQ(coarse.vertexCount(), 4250u);
    EXPECT_EQ(coarse.normals.size(), 4250u);
    EXPECT_EQ(coarse.triangleCount(), 8496u);
    EXPECT_NO_THROW(coarse.validate());

    MARION_REQUIRE_SHARED_DATA(nucleus, "allen-hipsc-cell06/mesh/nucleus.obj");
    EXPECT_EQ(readObj(nucleus).triangleCount(), 786u);

    // Triangles and quads of the same finer surface give the same triangle count.
    MARION_REQUIRE_SHARED_DATA(triangles, "allen-hipsc-cell06/mesh_s/cell.obj");
    MARION_REQUIRE_SHARED_DATA(quads, "allen-hipsc-cell06/mesh_sub1/cell.obj");
    const Mesh fine = readObj(triangles);
    const Mesh quad = readObj(quads);
    EXPECT_EQ(fine.triangleCount(), 50976u);
    EXPECT_EQ(quad.triangleCount(), 50976u);
    EXPECT_GE(fine.vertexCount(), 25490u);
    EXPECT_EQ(fine.normals.size(), fine.vertexCount());
    EXPECT_NO_THROW(fine.validate());
    EXPECT_NO_THROW(quad.validate());
}

} // namespace
} // namespace marion
