// PLY 1.0 (Turk 1994, paulbourke.net/dataformats/ply): a text header that
// declares elements and their properties, then the elements in that order as
// ascii text or little- or big-endian binary.

#include "GeometryParsing.h"

#include <marion/core/FileIo.h>
#include <marion/data/MeshFile.h>

#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace marion {
namespace {

using namespace geometryfile;

enum class PlyFormat { Ascii, BinaryLittle, BinaryBig };

struct PlyProperty {
    std::string name;
    Scalar type = Scalar::Float32;    // the value type; of the items for a list
    Scalar countType = Scalar::UInt8; // lists only
    bool list = false;
};

struct PlyElement {
    std::string name;
    std::uint64_t count = 0;
    std::vector<PlyProperty> properties;
    std::size_t headerAt = 0; // where its "element" line starts

    [[nodiscard]] std::optional<std::size_t> find(std::string_view property) const {
        for (std::size_t p = 0; p < properties.size(); ++p) {
            if (properties[p].name == property) {
                return p;
            }
        }
        return std::nullopt;
    }
};

struct PlyHeader {
    PlyFormat format = PlyFormat::Ascii;
    std::vector<PlyElement> elements;
};

std::optional<Scalar> plyScalar(std::string_view name) {
    struct Name {
        std::string_view text;
        Scalar type;
    };
    static constexpr Name NAMES[] = {
        {"char", Scalar::Int8},       {"int8", Scalar::Int8},      {"uchar", Scalar::UInt8},
        {"uint8", Scalar::UInt8},     {"short", Scalar::Int16},    {"int16", Scalar::Int16},
        {"ushort", Scalar::UInt16},   {"uint16", Scalar::UInt16},  {"int", Scalar::Int32},
        {"int32", Scalar::Int32},     {"uint", Scalar::UInt32},    {"uint32", Scalar::UInt32},
        {"int64", Scalar::Int64},     {"uint64", Scalar::UInt64},  {"float", Scalar::Float32},
        {"float32", Scalar::Float32}, {"double", Scalar::Float64}, {"float64", Scalar::Float64},
    };
    for (const Name& entry : NAMES) {
        if (entry.text == name) {
            return entry.type;
        }
    }
    return std::nullopt;
}

PlyHeader readHeader(Cursor& in) {
    PlyHeader header;
    std::size_t at = in.position();
    if (trim(in.line()) != "ply") {
        in.fail(at, "not a PLY file: it does not start with \"ply\"");
    }
    bool haveFormat = false;
    while (true) {
        at = in.position();
        if (in.atEnd()) {
            in.fail(at, "the header has no end_header line");
        }
        const std::string_view line = in.line();
        const std::vector<std::string_view> words = splitWords(line);
        if (words.empty() || words[0] == "comment" || words[0] == "obj_info") {
            continue;
        }
        if (words[0] == "end_header") {
            break;
        }
        if (words[0] == "format") {
            if (words.size() != 3 || words[2] != "1.0") {
                in.fail(at,
                        R"(expected "format ascii|binary_little_endian|binary_big_endian 1.0")");
            }
            if (words[1] == "ascii") {
                header.format = PlyFormat::Ascii;
            } else if (words[1] == "binary_little_endian") {
                header.format = PlyFormat::BinaryLittle;
            } else if (words[1] == "binary_big_endian") {
                header.format = PlyFormat::BinaryBig;
            } else {
                in.fail(at, "unknown PLY format " + excerpt(words[1]));
            }
            haveFormat = true;
        } else if (words[0] == "element") {
            std::int64_t count = 0;
            if (words.size() != 3 || parseInteger(words[2], count) != nullptr || count < 0) {
                in.fail(at, "expected \"element NAME COUNT\"");
            }
            for (const PlyElement& element : header.elements) {
                if (element.name == words[1]) {
                    in.fail(at, "element " + excerpt(words[1]) + " is declared twice");
                }
            }
            header.elements.push_back(
                {std::string(words[1]), static_cast<std::uint64_t>(count), {}, at});
        } else if (words[0] == "property") {
            if (header.elements.empty()) {
                in.fail(at, "a property before any element");
            }
            PlyProperty property;
            const bool list = words.size() == 5 && words[1] == "list";
            if (!list && words.size() != 3) {
                in.fail(at, R"(expected "property TYPE NAME" or "property list COUNT TYPE NAME")");
            }
            // The count type defaults to uint8 for plain properties; parsed
            // without std::optional, which GCC 12 at -O2 flags as
            // maybe-uninitialized.
            const auto type = plyScalar(words[list ? 3 : 1]);
            Scalar countType = Scalar::UInt8;
            if (list) {
                const auto parsed = plyScalar(words[2]);
                if (!parsed) {
                    in.fail(at, "unknown property type in " + excerpt(line));
                }
                countType = *parsed;
            }
            if (!type) {
                in.fail(at, "unknown property type in " + excerpt(line));
            }
            if (list && !isIntegerScalar(countType)) {
                in.fail(at, "a list count must have an integer type");
            }
            property.name = std::string(words.back());
            property.type = *type;
            property.countType = countType;
            property.list = list;
            header.elements.back().properties.push_back(std::move(property));
        } else {
            in.fail(at, "unknown header line " + excerpt(line));
        }
    }
    if (!haveFormat) {
        in.fail(at, "the header has no format line");
    }
    return header;
}

// Fewest bytes one instance of `element` can take: lists may be empty, and an
// ascii value is at least one character and a separator.
std::uint64_t smallestElementBytes(const PlyElement& element, PlyFormat format) {
    std::uint64_t bytes = 0;
    for (const PlyProperty& property : element.properties) {
        if (format == PlyFormat::Ascii) {
            bytes += 2;
        } else {
            bytes += scalarSize(property.list ? property.countType : property.type);
        }
    }
    return bytes;
}

class PlyBody {
public:
    PlyBody(Cursor& in, PlyFormat format)
        : mIn(in)
        , mFormat(format)
        , mEndian(format == PlyFormat::BinaryBig ? Endian::Big : Endian::Little) {}

    double real(Scalar type) {
        return mFormat == PlyFormat::Ascii ? mIn.asciiValue(type) : mIn.binaryReal(type, mEndian);
    }

    float coordinate(Scalar type, std::string_view name) {
        const std::size_t at = position();
        const double value = real(type);
        float out = 0.0f;
        if (!toFiniteFloat(value, out)) {
            mIn.fail(at, std::string(name) + " is not a finite float");
        }
        return out;
    }

    std::int64_t integer(Scalar type) {
        if (mFormat == PlyFormat::Ascii) {
            const double value = mIn.asciiValue(type);
            return static_cast<std::int64_t>(value);
        }
        return mIn.binaryInteger(type, mEndian);
    }

    std::uint64_t listCount(const PlyProperty& property) {
        const std::size_t at = position();
        const std::int64_t count = integer(property.countType);
        if (count < 0) {
            mIn.fail(at, "list " + property.name + " has a negative length");
        }
        mIn.requireRoom(static_cast<std::uint64_t>(count),
                        mFormat == PlyFormat::Ascii ? 2 : scalarSize(property.type),
                        "list " + property.name);
        return static_cast<std::uint64_t>(count);
    }

    void skip(const PlyProperty& property) {
        const std::uint64_t items = property.list ? listCount(property) : 1;
        if (mFormat != PlyFormat::Ascii) {
            mIn.skipBytes(items * scalarSize(property.type), "property " + property.name);
            return;
        }
        for (std::uint64_t i = 0; i < items; ++i) {
            if (mIn.word().empty()) {
                mIn.fail("the file ends inside property " + property.name);
            }
        }
    }

    // Where the next value starts (for ascii, past the white space before it).
    std::size_t position() {
        if (mFormat == PlyFormat::Ascii) {
            mIn.skipSpace();
        }
        return mIn.position();
    }

    [[nodiscard]] Cursor& cursor() noexcept { return mIn; }

private:
    Cursor& mIn;
    PlyFormat mFormat;
    Endian mEndian;
};

// Which properties of element vertex hold x y z and, when all three are
// there, nx ny nz.
struct VertexLayout {
    std::array<std::optional<std::size_t>, 6> slots;
    bool normals = false;
};

// Checked before the data is read, so that its errors name header lines.
VertexLayout vertexLayout(const Cursor& in, const PlyElement& element) {
    VertexLayout layout;
    const char* const names[] = {"x", "y", "z", "nx", "ny", "nz"};
    for (std::size_t s = 0; s < layout.slots.size(); ++s) {
        layout.slots[s] = element.find(names[s]);
        if (layout.slots[s] && element.properties[*layout.slots[s]].list) {
            in.fail(element.headerAt, std::string("vertex property ") + names[s] + " is a list");
        }
    }
    if (!layout.slots[0] || !layout.slots[1] || !layout.slots[2]) {
        in.fail(element.headerAt, "element vertex lacks property x, y or z");
    }
    layout.normals = layout.slots[3] && layout.slots[4] && layout.slots[5];
    return layout;
}

// The index of element face's list of vertex indices.
std::size_t faceList(const Cursor& in, const PlyElement& element) {
    auto list = element.find("vertex_indices");
    if (!list) {
        list = element.find("vertex_index");
    }
    if (!list) {
        in.fail(element.headerAt,
                "element face has no list property vertex_indices or vertex_index");
    }
    const PlyProperty& indices = element.properties[*list];
    if (!indices.list || !isIntegerScalar(indices.type)) {
        in.fail(element.headerAt, "face property " + indices.name + " must be a list of integers");
    }
    return *list;
}

void readVertices(PlyBody& body, const PlyElement& element, const VertexLayout& layout,
                  Mesh& mesh) {
    mesh.positions.resize(element.count);
    if (layout.normals) {
        mesh.normals.resize(element.count);
    }
    std::array<float, 6> values{};
    for (std::uint64_t v = 0; v < element.count; ++v) {
        for (std::size_t p = 0; p < element.properties.size(); ++p) {
            const PlyProperty& property = element.properties[p];
            bool used = false;
            for (std::size_t s = 0; s < layout.slots.size(); ++s) {
                if (layout.slots[s] == p && (s < 3 || layout.normals)) {
                    values[s] = body.coordinate(property.type, property.name);
                    used = true;
                }
            }
            if (!used) {
                body.skip(property);
            }
        }
        mesh.positions[v] = {values[0], values[1], values[2]};
        if (layout.normals) {
            mesh.normals[v] = {values[3], values[4], values[5]};
        }
    }
}

void readFaces(PlyBody& body, const PlyElement& element, std::size_t list,
               std::uint64_t vertexCount, Mesh& mesh) {
    const PlyProperty& indices = element.properties[list];
    std::vector<std::uint32_t> polygon;
    for (std::uint64_t f = 0; f < element.count; ++f) {
        for (std::size_t p = 0; p < element.properties.size(); ++p) {
            if (p != list) {
                body.skip(element.properties[p]);
                continue;
            }
            const std::size_t at = body.position();
            const std::uint64_t count = body.listCount(indices);
            if (count < 3) {
                body.cursor().fail(at, "face " + std::to_string(f) + " has " +
                                           std::to_string(count) + " vertices; a face needs 3");
            }
            polygon.resize(static_cast<std::size_t>(count));
            for (std::uint32_t& index : polygon) {
                const std::size_t indexAt = body.position();
                const std::int64_t value = body.integer(indices.type);
                if (value < 0 || static_cast<std::uint64_t>(value) >= vertexCount) {
                    body.cursor().fail(indexAt, "vertex index " + std::to_string(value) +
                                                    " is out of range (the file has " +
                                                    std::to_string(vertexCount) + " vertices)");
                }
                index = static_cast<std::uint32_t>(value);
            }
            for (std::size_t i = 1; i + 1 < polygon.size(); ++i) {
                mesh.indices.push_back(polygon[0]);
                mesh.indices.push_back(polygon[i]);
                mesh.indices.push_back(polygon[i + 1]);
            }
        }
    }
}

} // namespace

Mesh readPly(const std::filesystem::path& file) {
    const std::string bytes = readFileText(file);
    Cursor in(file, bytes);
    const PlyHeader header = readHeader(in);

    std::uint64_t vertexCount = 0;
    VertexLayout vertices;
    std::size_t faces = 0;
    for (const PlyElement& element : header.elements) {
        if (element.name == "vertex") {
            if (element.count > std::numeric_limits<std::uint32_t>::max()) {
                in.fail(element.headerAt, "more vertices than 32-bit indices can address");
            }
            vertexCount = element.count;
            vertices = vertexLayout(in, element);
        } else if (element.name == "face") {
            faces = faceList(in, element);
        }
    }
    // Every element is checked against what is left before any is read, so
    // a header with huge counts fails before a byte is allocated for them.
    // In ascii the last value needs no separator after it.
    const std::uint64_t room = in.left() + (header.format == PlyFormat::Ascii ? 1 : 0);
    std::uint64_t smallest = 0;
    for (const PlyElement& element : header.elements) {
        const std::uint64_t each = smallestElementBytes(element, header.format);
        if (each != 0 && element.count > room / each) {
            in.fail(element.headerAt, "element " + element.name + " declares " +
                                          std::to_string(element.count) + " items, more than the " +
                                          std::to_string(in.left()) +
                                          " bytes after the header can hold");
        }
        smallest += element.count * each;
        if (smallest > room) {
            in.fail(element.headerAt, "the elements declared need more than the " +
                                          std::to_string(in.left()) + " bytes after the header");
        }
    }

    // Header problems are reported by line, binary data by byte offset.
    in.setBinary(header.format != PlyFormat::Ascii);
    Mesh mesh;
    PlyBody body(in, header.format);
    for (const PlyElement& element : header.elements) {
        if (element.name == "vertex") {
            readVertices(body, element, vertices, mesh);
        } else if (element.name == "face") {
            readFaces(body, element, faces, vertexCount, mesh);
        } else if (!element.properties.empty()) {
            // (an element without properties takes no bytes, however many)
            for (std::uint64_t i = 0; i < element.count; ++i) {
                for (const PlyProperty& property : element.properties) {
                    body.skip(property);
                }
            }
        }
    }
    return mesh;
}

void writePly(const std::filesystem::path& file, const Mesh& mesh) {
    mesh.validate();
    const bool normals = !mesh.normals.empty();
    ByteWriter out;
    out.text("ply\nformat binary_little_endian 1.0\ncomment written by Marion\nelement vertex ");
    out.number(std::uint64_t{mesh.vertexCount()});
    out.text("\nproperty float x\nproperty float y\nproperty float z\n");
    if (normals) {
        out.text("property float nx\nproperty float ny\nproperty float nz\n");
    }
    out.text("element face ");
    out.number(std::uint64_t{mesh.triangleCount()});
    out.text("\nproperty list uchar uint vertex_indices\nend_header\n");
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        const glm::vec3 p = mesh.positions[v];
        out.binaryFloat(p.x, Endian::Little);
        out.binaryFloat(p.y, Endian::Little);
        out.binaryFloat(p.z, Endian::Little);
        if (normals) {
            const glm::vec3 n = mesh.normals[v];
            out.binaryFloat(n.x, Endian::Little);
            out.binaryFloat(n.y, Endian::Little);
            out.binaryFloat(n.z, Endian::Little);
        }
    }
    for (std::size_t i = 0; i < mesh.indices.size(); i += 3) {
        out.binaryUInt8(3);
        for (std::size_t k = 0; k < 3; ++k) {
            out.binaryUInt32(mesh.indices[i + k], Endian::Little);
        }
    }
    writeFileAtomically(file, out.bytes());
}

} // namespace marion
