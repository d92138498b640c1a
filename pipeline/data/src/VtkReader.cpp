// Legacy VTK POLYDATA: a 3-line header, then keyword lines, each followed by
// its values as ASCII words or big-endian binary. Keyword lines are read whole
// and split into words, as vtkDataReader does, so optional trailing arguments
// (SCALARS' component count) and the optional LOOKUP_TABLE line can be told
// from the data. Sections Marion has no use for are parsed past by their
// declared sizes, so files with colours, tensors, fields or metadata load.

#include "GeometryParsing.h"
#include "VtkPolyData.h"

#include <marion/core/FileIo.h>

#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace marion::geometryfile {
namespace {

struct VtkType {
    enum class Kind { Number, Bit, String };
    Kind kind = Kind::Number;
    Scalar scalar = Scalar::Float32;
};

std::optional<VtkType> vtkType(std::string_view name) {
    struct Name {
        std::string_view text;
        VtkType type;
    };
    using K = VtkType::Kind;
    static const Name NAMES[] = {
        {"bit", {K::Bit, Scalar::UInt8}},
        {"unsigned_char", {K::Number, Scalar::UInt8}},
        {"char", {K::Number, Scalar::Int8}},
        {"signed_char", {K::Number, Scalar::Int8}},
        {"short", {K::Number, Scalar::Int16}},
        {"unsigned_short", {K::Number, Scalar::UInt16}},
        {"int", {K::Number, Scalar::Int32}},
        {"unsigned_int", {K::Number, Scalar::UInt32}},
        // Legacy files store long as 64 bits on the LP64 systems that write them.
        {"long", {K::Number, Scalar::Int64}},
        {"unsigned_long", {K::Number, Scalar::UInt64}},
        // vtkDataWriter writes vtkIdType arrays as 32-bit int in legacy files.
        {"vtkidtype", {K::Number, Scalar::Int32}},
        {"float", {K::Number, Scalar::Float32}},
        {"double", {K::Number, Scalar::Float64}},
        {"vtktypeint8", {K::Number, Scalar::Int8}},
        {"vtktypeuint8", {K::Number, Scalar::UInt8}},
        {"vtktypeint16", {K::Number, Scalar::Int16}},
        {"vtktypeuint16", {K::Number, Scalar::UInt16}},
        {"vtktypeint32", {K::Number, Scalar::Int32}},
        {"vtktypeuint32", {K::Number, Scalar::UInt32}},
        {"vtktypeint64", {K::Number, Scalar::Int64}},
        {"vtktypeuint64", {K::Number, Scalar::UInt64}},
        {"vtktypefloat32", {K::Number, Scalar::Float32}},
        {"vtktypefloat64", {K::Number, Scalar::Float64}},
        {"string", {K::String, Scalar::UInt8}},
        {"utf8_string", {K::String, Scalar::UInt8}},
    };
    const std::string lower = lowercase(name);
    for (const Name& entry : NAMES) {
        if (entry.text == lower) {
            return entry.type;
        }
    }
    return std::nullopt;
}

// What a data array's name says it holds, for the arrays Marion uses.
enum class ArrayMeaning { Other, Radius, Diameter, FibreId };

ArrayMeaning meaningOf(std::string_view name) {
    const std::string lower = lowercase(name);
    const auto has = [&lower](std::string_view part) {
        return lower.find(part) != std::string::npos;
    };
    if (has("radius") || has("radii")) {
        return ArrayMeaning::Radius;
    }
    if (has("width") || has("diameter")) {
        return ArrayMeaning::Diameter;
    }
    if (lower == "fibre_id" || lower == "fibreid" || lower == "fiber_id" || lower == "fiberid") {
        return ArrayMeaning::FibreId;
    }
    return ArrayMeaning::Other;
}

enum class Section { Dataset, PointData, CellData };

struct KeywordLine {
    std::size_t at = 0;
    std::string keyword; // lowercased: vtkDataReader is case-insensitive
    std::vector<std::string_view> words;
};

class VtkParser {
public:
    VtkParser(const std::filesystem::path& file, std::string_view bytes, VtkUse use)
        : mIn(file, bytes)
        , mUse(use) {}

    VtkPolyData run() {
        header();
        KeywordLine line;
        if (!nextLine(line)) {
            return std::move(mData); // a header alone: an empty dataset
        }
        if (line.keyword != "dataset" || line.words.size() != 2) {
            mIn.fail(line.at, "expected \"DATASET POLYDATA\"");
        }
        if (!equalsIgnoreCase(line.words[1], "polydata")) {
            mIn.fail(line.at, "DATASET " + std::string(line.words[1]) +
                                  " is not POLYDATA, which is what holds meshes and centre-lines");
        }
        while (nextLine(line)) {
            keyword(line);
        }
        return std::move(mData);
    }

private:
    void header() {
        std::size_t at = mIn.position();
        const std::string first = lowercase(trim(mIn.line()));
        constexpr std::string_view PREFIX = "# vtk datafile version";
        if (!first.starts_with(PREFIX)) {
            mIn.fail(at, "not a legacy VTK file: it does not start with "
                         "\"# vtk DataFile Version\"");
        }
        const std::string_view version = trim(std::string_view(first).substr(PREFIX.size()));
        const std::size_t dot = version.find('.');
        std::int64_t major = 0;
        std::int64_t minor = 0;
        if (dot == std::string_view::npos || parseInteger(version.substr(0, dot), major) ||
            parseInteger(version.substr(dot + 1), minor)) {
            mIn.fail(at, "version " + excerpt(version) + " is not a number x.y");
        }
        if (major < 2 || major > 5) {
            mIn.fail(at, "version " + std::string(version) +
                             " is not supported (legacy VTK 2.0 to 5.1)");
        }
        (void)mIn.line(); // the title, free text
        at = mIn.position();
        const std::string_view format = trim(mIn.line());
        if (equalsIgnoreCase(format, "binary")) {
            mBinary = true;
        } else if (!equalsIgnoreCase(format, "ascii")) {
            mIn.fail(at, "the third line must be ASCII or BINARY, not " + excerpt(format));
        }
        mIn.setBinary(mBinary);
    }

    // The next non-blank line as words; false at the end of the file.
    bool nextLine(KeywordLine& out) {
        mIn.skipSpace();
        if (mIn.atEnd()) {
            return false;
        }
        out.at = mIn.position();
        out.words = splitWords(mIn.line());
        out.keyword = lowercase(out.words.front());
        return true;
    }

    void keyword(const KeywordLine& line) {
        const std::string& key = line.keyword;
        if (key == "points") {
            points(line);
        } else if (key == "vertices") {
            cells(line, mData.vertices, 1);
        } else if (key == "lines") {
            cells(line, mData.lines, 0);
        } else if (key == "polygons") {
            cells(line, mData.polygons, 3);
        } else if (key == "triangle_strips") {
            cells(line, mData.strips, 3);
        } else if (key == "point_data") {
            const std::uint64_t count = argument(line, 1, "POINT_DATA COUNT");
            if (count != mData.points.size()) {
                mIn.fail(line.at, "POINT_DATA " + std::to_string(count) + " but the file has " +
                                      std::to_string(mData.points.size()) + " points");
            }
            mSection = Section::PointData;
            mSectionCount = count;
            mSeenPointData = true;
        } else if (key == "cell_data") {
            const std::uint64_t count = argument(line, 1, "CELL_DATA COUNT");
            const std::size_t cells = mData.vertices.count() + mData.lines.count() +
                                      mData.polygons.count() + mData.strips.count();
            if (count != cells) {
                mIn.fail(line.at, "CELL_DATA " + std::to_string(count) + " but the file has " +
                                      std::to_string(cells) + " cells");
            }
            mSection = Section::CellData;
            mSectionCount = count;
            mSeenCellData = true;
        } else if (key == "field") {
            field(line);
        } else if (key == "metadata") {
            metadata();
        } else if (mSection != Section::Dataset && attribute(line)) {
            return;
        } else {
            mIn.fail(line.at, "unknown or misplaced keyword " + excerpt(line.words.front()));
        }
    }

    [[nodiscard]] std::uint64_t argument(const KeywordLine& line, std::size_t index,
                                         const char* usage) const {
        std::int64_t value = 0;
        if (index >= line.words.size() || parseInteger(line.words[index], value) || value < 0) {
            mIn.fail(line.at, std::string("expected \"") + usage + "\"");
        }
        return static_cast<std::uint64_t>(value);
    }

    [[nodiscard]] VtkType type(const KeywordLine& line, std::size_t index) const {
        const auto found = index < line.words.size() ? vtkType(line.words[index]) : std::nullopt;
        if (!found) {
            mIn.fail(line.at, "unknown data type in " + excerpt(line.words.front()) + " line");
        }
        return *found;
    }

    [[nodiscard]] std::uint64_t product(std::uint64_t a, std::uint64_t b, std::size_t at) const {
        if (a != 0 && b > std::numeric_limits<std::uint64_t>::max() / a) {
            mIn.fail(at, "the declared sizes overflow");
        }
        return a * b;
    }

    // Throws unless `values` values of `type` fit in what is left: at least
    // their size in binary, one character and a separator each in ASCII.
    // `at` is the keyword line that declared them.
    void requireRoom(std::uint64_t values, const VtkType& type, std::string_view what,
                     std::size_t at) const {
        const std::uint64_t room = mIn.left();
        bool fits = true;
        if (type.kind == VtkType::Kind::String) {
            fits = values <= room + 1; // one line each, maybe empty
        } else if (!mBinary) {
            fits = values <= (room + 1) / 2;
        } else if (type.kind == VtkType::Kind::Bit) {
            fits = values / 8 <= room;
        } else {
            fits = values <= room / scalarSize(type.scalar);
        }
        if (!fits) {
            mIn.fail(at, std::string(what) + " declares " + std::to_string(values) +
                             " values, but only " + std::to_string(room) +
                             " bytes are left in the file");
        }
    }

    std::size_t valueAt() {
        if (!mBinary) {
            mIn.skipSpace();
        }
        return mIn.position();
    }

    double value(Scalar type) {
        return mBinary ? mIn.binaryReal(type, Endian::Big) : mIn.asciiValue(type);
    }

    std::int64_t integer(Scalar type) {
        return mBinary ? mIn.binaryInteger(type, Endian::Big) : mIn.asciiInteger();
    }

    float finiteValue(Scalar type, const char* what, std::uint64_t index) {
        const std::size_t at = valueAt();
        float out = 0.0f;
        if (!toFiniteFloat(value(type), out)) {
            mIn.fail(at, std::string(what) + " " + std::to_string(index) + " is not finite");
        }
        return out;
    }

    void readVectors(PagedArray<glm::vec3>& out, std::uint64_t count, Scalar type,
                     const char* what) {
        out.resize(static_cast<std::size_t>(count));
        for (std::uint64_t i = 0; i < count; ++i) {
            glm::vec3 v{0.0f};
            for (int axis = 0; axis < 3; ++axis) {
                v[axis] = finiteValue(type, what, i);
            }
            out[static_cast<std::size_t>(i)] = v;
        }
    }

    void points(const KeywordLine& line) {
        if (mHavePoints) {
            mIn.fail(line.at, "a second POINTS section");
        }
        if (mSeenPointData) {
            mIn.fail(line.at, "POINTS after POINT_DATA");
        }
        const std::uint64_t count = argument(line, 1, "POINTS COUNT TYPE");
        const VtkType pointType = type(line, 2);
        if (pointType.kind != VtkType::Kind::Number) {
            mIn.fail(line.at, "points must be numbers");
        }
        if (count > std::numeric_limits<std::uint32_t>::max()) {
            mIn.fail(line.at, "more points than 32-bit indices can address");
        }
        requireRoom(product(count, 3, line.at), pointType, "POINTS", line.at);
        readVectors(mData.points, count, pointType.scalar, "point");
        mHavePoints = true;
    }

    std::uint32_t pointIndex(Scalar type) {
        const std::size_t at = valueAt();
        const std::int64_t index = integer(type);
        if (index < 0 || static_cast<std::uint64_t>(index) >= mData.points.size()) {
            mIn.fail(at, "point index " + std::to_string(index) +
                             " is out of range (the file has " +
                             std::to_string(mData.points.size()) + " points)");
        }
        return static_cast<std::uint32_t>(index);
    }

    void cells(const KeywordLine& line, VtkCells& cells, std::uint64_t fewestPoints) {
        const std::string name(line.words.front());
        if (!cells.where.empty()) {
            mIn.fail(line.at, "a second " + std::string(line.words.front()) + " section");
        }
        if (mSeenCellData) {
            mIn.fail(line.at, std::string(line.words.front()) + " after CELL_DATA");
        }
        if (!mHavePoints) {
            mIn.fail(line.at, std::string(line.words.front()) + " before POINTS");
        }
        cells.where = mIn.where(line.at);
        const std::uint64_t first = argument(line, 1, "CELLS COUNT SIZE");
        const std::uint64_t second = argument(line, 2, "CELLS COUNT SIZE");
        // VTK 5.x writes "OFFSETS type" and "CONNECTIVITY type" arrays after
        // the cell line; older versions write each cell as "n i0 ... in-1".
        const std::size_t mark = mIn.position();
        KeywordLine offsets;
        if (nextLine(offsets) && offsets.keyword == "offsets") {
            modernCells(cells, first, second, offsets, fewestPoints);
            return;
        }
        mIn.seek(mark);
        legacyCells(cells, first, second, name, fewestPoints, line.at);
    }

    void legacyCells(VtkCells& cells, std::uint64_t count, std::uint64_t size,
                     const std::string& name, std::uint64_t fewestPoints, std::size_t at) {
        requireRoom(size, {VtkType::Kind::Number, Scalar::Int32}, name, at);
        if (size > std::numeric_limits<std::uint32_t>::max() || count > size) {
            mIn.fail(at, name + " declares " + std::to_string(count) + " cells in " +
                             std::to_string(size) + " values");
        }
        cells.offsets.push_back(0);
        std::uint64_t used = 0;
        for (std::uint64_t c = 0; c < count; ++c) {
            const std::size_t countAt = valueAt();
            const std::int64_t points = integer(Scalar::Int32);
            if (points < 0 || used + 1 + static_cast<std::uint64_t>(points) > size) {
                mIn.fail(countAt, "cell " + std::to_string(c) + " has " + std::to_string(points) +
                                      " points, more than the declared size allows");
            }
            if (static_cast<std::uint64_t>(points) < fewestPoints) {
                mIn.fail(countAt, "cell " + std::to_string(c) + " has " + std::to_string(points) +
                                      " points, too few for a " + name + " cell");
            }
            used += 1 + static_cast<std::uint64_t>(points);
            for (std::int64_t p = 0; p < points; ++p) {
                cells.connectivity.push_back(pointIndex(Scalar::Int32));
            }
            cells.offsets.push_back(static_cast<std::uint32_t>(cells.connectivity.size()));
        }
        if (used != size) {
            mIn.fail(at, name + " declares " + std::to_string(size) +
                             " values but its cells hold " + std::to_string(used));
        }
    }

    void modernCells(VtkCells& cells, std::uint64_t offsetCount, std::uint64_t size,
                     const KeywordLine& offsetsLine, std::uint64_t fewestPoints) {
        const VtkType offsetType = type(offsetsLine, 1);
        if (offsetType.kind != VtkType::Kind::Number || !isIntegerScalar(offsetType.scalar)) {
            mIn.fail(offsetsLine.at, "OFFSETS must have an integer type");
        }
        if (size > std::numeric_limits<std::uint32_t>::max() || (offsetCount == 0 && size != 0)) {
            mIn.fail(offsetsLine.at, "the cells declare " + std::to_string(offsetCount) +
                                         " offsets for " + std::to_string(size) + " indices");
        }
        requireRoom(offsetCount, offsetType, "OFFSETS", offsetsLine.at);
        std::int64_t previous = 0;
        for (std::uint64_t i = 0; i < offsetCount; ++i) {
            const std::size_t at = valueAt();
            const std::int64_t offset = integer(offsetType.scalar);
            const bool ordered = i == 0 ? offset == 0 : offset >= previous;
            if (!ordered || static_cast<std::uint64_t>(offset) > size) {
                mIn.fail(at, "offset " + std::to_string(i) + " is " + std::to_string(offset) +
                                 ": offsets must start at 0 and grow up to " +
                                 std::to_string(size));
            }
            if (i > 0 && static_cast<std::uint64_t>(offset - previous) < fewestPoints) {
                mIn.fail(at, "cell " + std::to_string(i - 1) + " has too few points");
            }
            cells.offsets.push_back(static_cast<std::uint32_t>(offset));
            previous = offset;
        }
        if (offsetCount > 0 && static_cast<std::uint64_t>(previous) != size) {
            mIn.fail("the last offset is " + std::to_string(previous) + " but there are " +
                     std::to_string(size) + " indices");
        }
        KeywordLine connectivityLine;
        if (!nextLine(connectivityLine) || connectivityLine.keyword != "connectivity") {
            mIn.fail("expected \"CONNECTIVITY type\" after the offsets");
        }
        const VtkType indexType = type(connectivityLine, 1);
        if (indexType.kind != VtkType::Kind::Number || !isIntegerScalar(indexType.scalar)) {
            mIn.fail(connectivityLine.at, "CONNECTIVITY must have an integer type");
        }
        requireRoom(size, indexType, "CONNECTIVITY", connectivityLine.at);
        for (std::uint64_t i = 0; i < size; ++i) {
            cells.connectivity.push_back(pointIndex(indexType.scalar));
        }
    }

    // SCALARS and the other attribute keywords of POINT_DATA and CELL_DATA;
    // false for a keyword that is none of them.
    bool attribute(const KeywordLine& line) {
        const std::string& key = line.keyword;
        if (key == "scalars") {
            scalars(line);
        } else if (key == "color_scalars") {
            const std::uint64_t components = argument(line, 2, "COLOR_SCALARS NAME COUNT");
            // Colours are unsigned char in binary files and floats in ASCII.
            skip(product(mSectionCount, components, line.at),
                 {VtkType::Kind::Number, mBinary ? Scalar::UInt8 : Scalar::Float32}, key, line.at);
        } else if (key == "lookup_table") {
            const std::uint64_t entries = argument(line, 2, "LOOKUP_TABLE NAME SIZE");
            skip(product(entries, 4, line.at),
                 {VtkType::Kind::Number, mBinary ? Scalar::UInt8 : Scalar::Float32}, key, line.at);
        } else if (key == "vectors" || key == "normals") {
            const VtkType vectorType = type(line, 2);
            const std::uint64_t values = product(mSectionCount, 3, line.at);
            if (key == "normals" && mSection == Section::PointData && mUse == VtkUse::Surface &&
                !mData.hasNormals && vectorType.kind == VtkType::Kind::Number) {
                requireRoom(values, vectorType, "NORMALS", line.at);
                readVectors(mData.normals, mSectionCount, vectorType.scalar, "normal");
                mData.hasNormals = true;
            } else {
                skip(values, vectorType, key, line.at);
            }
        } else if (key == "texture_coordinates") {
            const std::uint64_t dimension = argument(line, 2, "TEXTURE_COORDINATES NAME DIM TYPE");
            if (dimension < 1 || dimension > 3) {
                mIn.fail(line.at, "texture coordinates have 1 to 3 components");
            }
            skip(product(mSectionCount, dimension, line.at), type(line, 3), key, line.at);
        } else if (key == "tensors" || key == "tensors6") {
            skip(product(mSectionCount, key == "tensors" ? 9 : 6, line.at), type(line, 2), key,
                 line.at);
        } else if (key == "global_ids" || key == "pedigree_ids" || key == "edge_flags") {
            skip(mSectionCount, type(line, 2), key, line.at);
        } else {
            return false;
        }
        return true;
    }

    void scalars(const KeywordLine& line) {
        if (line.words.size() < 3) {
            mIn.fail(line.at, "expected \"SCALARS NAME TYPE [COMPONENTS]\"");
        }
        const VtkType scalarType = type(line, 2);
        const std::uint64_t components =
            line.words.size() > 3 ? argument(line, 3, "SCALARS NAME TYPE [COMPONENTS]") : 1;
        if (components < 1 || components > 4) {
            mIn.fail(line.at, "SCALARS have 1 to 4 components");
        }
        // "LOOKUP_TABLE name" names the table for these scalars; vtkDataWriter
        // always writes it, other writers sometimes leave it out.
        const std::size_t mark = mIn.position();
        KeywordLine table;
        if (!nextLine(table) || table.keyword != "lookup_table" || table.words.size() != 2) {
            mIn.seek(mark);
        }
        use(line.words[1], components, mSectionCount, scalarType, line.at);
    }

    // Reads an array of `tuples` x `components` values that Marion may use,
    // or parses past it.
    void use(std::string_view name, std::uint64_t components, std::uint64_t tuples,
             const VtkType& arrayType, std::size_t at) {
        const std::uint64_t values = product(components, tuples, at);
        const ArrayMeaning meaning = meaningOf(name);
        const bool single =
            components == 1 && tuples == mSectionCount && arrayType.kind == VtkType::Kind::Number;
        const bool centreLines = mUse == VtkUse::CentreLines && single;
        const bool radius = meaning == ArrayMeaning::Radius || meaning == ArrayMeaning::Diameter;
        // A radius array is preferred over a width array, whatever the order.
        if (centreLines && mSection == Section::PointData && radius &&
            (!mData.hasRadii || (mRadiiFromDiameter && meaning == ArrayMeaning::Radius))) {
            requireRoom(values, arrayType, name, at);
            radii(tuples, arrayType.scalar, meaning == ArrayMeaning::Diameter);
            return;
        }
        if (centreLines && mSection == Section::CellData && meaning == ArrayMeaning::FibreId &&
            !mData.hasFibreIds) {
            requireRoom(values, arrayType, name, at);
            fibreIds(tuples, arrayType.scalar);
            return;
        }
        skip(values, arrayType, name, at);
    }

    void radii(std::uint64_t count, Scalar type, bool diameter) {
        mData.radii.resize(static_cast<std::size_t>(count));
        for (std::uint64_t i = 0; i < count; ++i) {
            const std::size_t at = valueAt();
            const float r = finiteValue(type, "radius", i);
            if (r < 0.0f) {
                mIn.fail(at, "radius " + std::to_string(i) + " is negative");
            }
            mData.radii[static_cast<std::size_t>(i)] = diameter ? r * 0.5f : r;
        }
        mData.hasRadii = true;
        mRadiiFromDiameter = diameter;
    }

    void fibreIds(std::uint64_t count, Scalar type) {
        mData.fibreIds.resize(static_cast<std::size_t>(count));
        for (std::uint64_t i = 0; i < count; ++i) {
            const std::size_t at = valueAt();
            const double id = value(type);
            if (!(id >= 0.0 && id <= std::numeric_limits<std::uint32_t>::max()) ||
                id != static_cast<double>(static_cast<std::uint32_t>(id))) {
                mIn.fail(at, "fibre id " + std::to_string(i) + " is not an integer in 0..2^32-1");
            }
            mData.fibreIds[static_cast<std::size_t>(i)] = static_cast<std::uint32_t>(id);
        }
        mData.hasFibreIds = true;
    }

    void skip(std::uint64_t values, const VtkType& arrayType, std::string_view what,
              std::size_t at) {
        requireRoom(values, arrayType, what, at);
        if (arrayType.kind == VtkType::Kind::String) {
            if (mBinary) {
                mIn.fail(at, "binary string arrays are not supported");
            }
            // ASCII strings are written one per line.
            for (std::uint64_t i = 0; i < values; ++i) {
                if (mIn.atEnd()) {
                    mIn.fail("the file ends inside " + std::string(what));
                }
                (void)mIn.line();
            }
            return;
        }
        if (mBinary) {
            const std::uint64_t bytes = arrayType.kind == VtkType::Kind::Bit
                                            ? (values + 7) / 8
                                            : values * scalarSize(arrayType.scalar);
            mIn.skipBytes(bytes, what);
            return;
        }
        for (std::uint64_t i = 0; i < values; ++i) {
            if (mIn.word().empty()) {
                mIn.fail("the file ends inside " + std::string(what));
            }
        }
    }

    // "FIELD name n" and n arrays "name components tuples type" + values.
    void field(const KeywordLine& line) {
        const std::uint64_t arrays = argument(line, 2, "FIELD NAME ARRAYS");
        if (arrays > (mIn.left() + 1) / 2) {
            mIn.fail(line.at, "FIELD declares " + std::to_string(arrays) +
                                  " arrays, more than the rest of the file can hold");
        }
        for (std::uint64_t a = 0; a < arrays; ++a) {
            KeywordLine array;
            do {
                if (!nextLine(array)) {
                    mIn.fail("the file ends inside FIELD " +
                             std::string(line.words.size() > 1 ? line.words[1] : ""));
                }
                if (array.keyword == "metadata") {
                    metadata();
                }
            } while (array.keyword == "metadata");
            if (array.keyword == "null_array") {
                continue;
            }
            const std::uint64_t components = argument(array, 1, "NAME COMPONENTS TUPLES TYPE");
            const std::uint64_t tuples = argument(array, 2, "NAME COMPONENTS TUPLES TYPE");
            const VtkType arrayType = type(array, 3);
            if (mSection == Section::Dataset) {
                skip(product(components, tuples, array.at), arrayType, array.words.front(),
                     array.at);
            } else {
                use(array.words.front(), components, tuples, arrayType, array.at);
            }
        }
    }

    // METADATA blocks (VTK 8.1 and later) end at a blank line.
    void metadata() {
        while (!mIn.atEnd() && !trim(mIn.line()).empty()) {
        }
    }

    Cursor mIn;
    VtkUse mUse;
    bool mBinary = false;
    VtkPolyData mData;
    bool mHavePoints = false;
    bool mSeenPointData = false;
    bool mSeenCellData = false;
    bool mRadiiFromDiameter = false;
    Section mSection = Section::Dataset;
    std::uint64_t mSectionCount = 0;
};

} // namespace

VtkPolyData readVtkPolyData(const std::filesystem::path& file, VtkUse use) {
    const std::string bytes = readFileText(file);
    return VtkParser(file, bytes, use).run();
}

} // namespace marion::geometryfile
