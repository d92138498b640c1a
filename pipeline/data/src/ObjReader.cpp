// Wavefront OBJ: only the polygonal subset (v, vn, f) matters for a surface;
// every other statement of the format is recognised and skipped, so that
// anything unrecognised (a binary file, a typo) is reported, not ignored.

#include "GeometryParsing.h"

#include <marion/core/FileIo.h>
#include <marion/data/MeshFile.h>

#include <algorithm>
#include <array>
#include <limits>
#include <unordered_map>
#include <utility>

namespace marion {
namespace {

using namespace geometryfile;

constexpr std::uint32_t NO_NORMAL = std::numeric_limits<std::uint32_t>::max();

// Statements of the OBJ specification that carry nothing for a triangle
// surface: free-form geometry, grouping, materials, display (texture
// coordinates are only counted, to check the indices that refer to them).
constexpr std::array<std::string_view, 34> IGNORED_STATEMENTS = {
    "vp",       "l",      "p",          "o",         "g",     "s",     "mg",   "usemtl", "mtllib",
    "usemap",   "maplib", "cstype",     "deg",       "bmat",  "step",  "curv", "curv2",  "surf",
    "parm",     "trim",   "hole",       "scrv",      "sp",    "end",   "con",  "bevel",  "c_interp",
    "d_interp", "lod",    "shadow_obj", "trace_obj", "ctech", "stech", "call",
};

struct Corner {
    std::uint32_t position;
    std::uint32_t normal;
};

// The largest positive index seen for one kind of element and its line:
// positive indices may refer ahead, so they are checked once at the end.
struct Largest {
    std::int64_t index = 0;
    std::size_t line = 0;
};

class ObjParser {
public:
    explicit ObjParser(std::filesystem::path file)
        : mFile(std::move(file)) {}

    void statement(std::string_view text, std::size_t line) {
        mLine = line;
        if (const std::size_t hash = text.find('#'); hash != std::string_view::npos) {
            text = text.substr(0, hash);
        }
        const std::string_view keyword = nextWord(text);
        if (keyword.empty()) {
            return;
        }
        if (keyword == "v") {
            mPositions.push_back(vector(text, "v"));
        } else if (keyword == "vn") {
            mNormals.push_back(vector(text, "vn"));
        } else if (keyword == "vt") {
            ++mTexcoordCount;
        } else if (keyword == "f") {
            face(text);
        } else if (std::find(IGNORED_STATEMENTS.begin(), IGNORED_STATEMENTS.end(), keyword) ==
                   IGNORED_STATEMENTS.end()) {
            fail("unknown statement " + excerpt(keyword));
        }
    }

    Mesh finish() {
        checkLargest(mLargestPosition, mPositions.size(), "vertices");
        checkLargest(mLargestTexcoord, mTexcoordCount, "texture coordinates");
        checkLargest(mLargestNormal, mNormals.size(), "normals");
        Mesh mesh;
        if (mAnyWithNormal && !mAnyWithoutNormal) {
            // One output vertex per distinct (position, normal) pair, so that
            // a position with two normals (a crease) keeps both.
            std::unordered_map<std::uint64_t, std::uint32_t> vertexOf;
            for (const Corner& corner : mCorners) {
                const std::uint64_t key = (std::uint64_t{corner.position} << 32) | corner.normal;
                const auto [it, inserted] =
                    vertexOf.try_emplace(key, static_cast<std::uint32_t>(mesh.positions.size()));
                if (inserted) {
                    mesh.positions.push_back(mPositions[corner.position]);
                    mesh.normals.push_back(mNormals[corner.normal]);
                }
                mesh.indices.push_back(it->second);
            }
        } else {
            mesh.positions = std::move(mPositions);
            for (const Corner& corner : mCorners) {
                mesh.indices.push_back(corner.position);
            }
        }
        return mesh;
    }

private:
    [[noreturn]] void fail(const std::string& why) const { failAtLine(mFile, mLine, why); }

    [[nodiscard]] float number(std::string_view text) const {
        float value = 0.0f;
        if (const char* why = parseFloat(text, value)) {
            fail(excerpt(text) + " " + why);
        }
        return value;
    }

    // `v x y z [w | r g b]` or `vn x y z`: the first three numbers.
    [[nodiscard]] glm::vec3 vector(std::string_view text, std::string_view keyword) const {
        glm::vec3 v{0.0f};
        for (int axis = 0; axis < 3; ++axis) {
            const std::string_view word = nextWord(text);
            if (word.empty()) {
                fail(std::string(keyword) + " needs three coordinates");
            }
            v[axis] = number(word);
        }
        return v;
    }

    // A 1-based index, or negative relative to the `count` elements so far,
    // as a 0-based index.
    std::uint32_t index(std::string_view text, std::size_t count, Largest& largest,
                        const char* kind) const {
        std::int64_t value = 0;
        if (const char* why = parseInteger(text, value)) {
            fail(std::string(kind) + " index " + excerpt(text) + " " + why);
        }
        if (value == 0) {
            fail(std::string(kind) + " index 0 is not valid: OBJ counts from 1");
        }
        if (value < 0) {
            if (static_cast<std::uint64_t>(-(value + 1)) >= count) {
                fail(std::string(kind) + " index " + std::to_string(value) +
                     " reaches before the " + "first of the " + std::to_string(count) +
                     " defined so far");
            }
            return static_cast<std::uint32_t>(static_cast<std::int64_t>(count) + value);
        }
        if (value > std::numeric_limits<std::uint32_t>::max()) {
            fail(std::string(kind) + " index " + std::to_string(value) + " is out of range");
        }
        if (value > largest.index) {
            largest = {value, mLine};
        }
        return static_cast<std::uint32_t>(value - 1);
    }

    // `v`, `v/vt`, `v//vn` or `v/vt/vn`.
    Corner corner(std::string_view text) {
        std::array<std::string_view, 3> parts{};
        std::size_t partCount = 0;
        std::string_view rest = text;
        while (true) {
            const std::size_t slash = rest.find('/');
            if (partCount == parts.size()) {
                fail("face vertex " + excerpt(text) + " has more than three parts");
            }
            parts[partCount++] = rest.substr(0, slash);
            if (slash == std::string_view::npos) {
                break;
            }
            rest.remove_prefix(slash + 1);
        }
        if (parts[0].empty()) {
            fail("face vertex " + excerpt(text) + " has no position index");
        }
        Corner out{index(parts[0], mPositions.size(), mLargestPosition, "vertex"), NO_NORMAL};
        if (partCount > 1 && !parts[1].empty()) {
            (void)index(parts[1], mTexcoordCount, mLargestTexcoord, "texture coordinate");
        }
        if (partCount > 2 && !parts[2].empty()) {
            out.normal = index(parts[2], mNormals.size(), mLargestNormal, "normal");
        }
        (out.normal == NO_NORMAL ? mAnyWithoutNormal : mAnyWithNormal) = true;
        return out;
    }

    void face(std::string_view text) {
        std::string_view word = nextWord(text);
        std::array<Corner, 2> fan{};
        std::size_t count = 0;
        for (; !word.empty(); word = nextWord(text), ++count) {
            const Corner c = corner(word);
            if (count < 2) {
                fan[count] = c;
                continue;
            }
            mCorners.push_back(fan[0]);
            mCorners.push_back(fan[1]);
            mCorners.push_back(c);
            fan[1] = c;
        }
        if (count < 3) {
            fail("a face needs at least three vertices, this one has " + std::to_string(count));
        }
    }

    void checkLargest(const Largest& largest, std::size_t count, const char* kind) const {
        if (largest.index > static_cast<std::int64_t>(count)) {
            failAtLine(mFile, largest.line,
                       "index " + std::to_string(largest.index) + " but the file has only " +
                           std::to_string(count) + " " + kind);
        }
    }

    std::filesystem::path mFile;
    std::size_t mLine = 0;
    PagedArray<glm::vec3> mPositions;
    PagedArray<glm::vec3> mNormals;
    std::size_t mTexcoordCount = 0;
    PagedArray<Corner> mCorners; // three per triangle
    Largest mLargestPosition;
    Largest mLargestTexcoord;
    Largest mLargestNormal;
    bool mAnyWithNormal = false;
    bool mAnyWithoutNormal = false;
};

} // namespace

Mesh readObj(const std::filesystem::path& file) {
    const std::string text = readFileText(file);
    ObjParser parser(file);
    LineReader lines(text);
    std::string joined; // a statement continued over lines with '\'
    std::size_t joinedLine = 0;
    for (std::string_view line; lines.next(line);) {
        const bool continues = !line.empty() && line.back() == '\\';
        if (continues || !joined.empty()) {
            if (joined.empty()) {
                joinedLine = lines.number();
            }
            joined.append(continues ? line.substr(0, line.size() - 1) : line);
            joined += ' ';
            if (continues) {
                continue;
            }
            parser.statement(joined, joinedLine);
            joined.clear();
            continue;
        }
        parser.statement(line, lines.number());
    }
    if (!joined.empty()) {
        parser.statement(joined, joinedLine);
    }
    return parser.finish();
}

} // namespace marion
