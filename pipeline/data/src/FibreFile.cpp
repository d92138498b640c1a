#include "GeometryParsing.h"
#include "VtkPolyData.h"

#include <marion/core/FileIo.h>
#include <marion/data/FibreFile.h>

#include <array>
#include <limits>
#include <vector>

namespace marion {

using namespace geometryfile;

FibreSet readFibres(const std::filesystem::path& file) {
    const std::string extension = lowercase(file.extension().string());
    if (extension == ".vtk") {
        return readVtkFibres(file);
    }
    if (extension == ".swc") {
        return readSwc(file);
    }
    if (extension == ".txt" || extension == ".xyz") {
        return readFibreText(file);
    }
    throw DataFileError(file.string(), "file name",
                        "extension " + excerpt(extension) +
                            " is not a centre-line format Marion reads (.vtk, .swc, .txt, .xyz)");
}

FibreSet readVtkFibres(const std::filesystem::path& file) {
    const VtkPolyData data = readVtkPolyData(file, VtkUse::CentreLines);
    const VtkCells& lines = data.lines;
    if (lines.count() == 0 && data.polygons.count() + data.strips.count() > 0) {
        throw DataFileError(file.string(),
                            data.polygons.count() > 0 ? data.polygons.where : data.strips.where,
                            "the file holds a surface (POLYGONS or TRIANGLE_STRIPS) but no "
                            "centre-lines (LINES); read it as a mesh");
    }
    FibreSet fibres;
    std::vector<glm::vec3> points;
    std::vector<float> radii;
    for (std::size_t c = 0; c < lines.count(); ++c) {
        points.clear();
        radii.clear();
        for (std::uint32_t i = lines.offsets[c]; i < lines.offsets[c + 1]; ++i) {
            const std::uint32_t point = lines.connectivity[i];
            points.push_back(data.points[point]);
            if (data.hasRadii) {
                radii.push_back(data.radii[point]);
            }
        }
        // CELL_DATA counts the vertex cells first, then the lines.
        const std::uint32_t id = data.hasFibreIds ? data.fibreIds[data.vertices.count() + c]
                                                  : static_cast<std::uint32_t>(c);
        addFibre(fibres, file, lines.where, id, points, radii);
    }
    return fibres;
}

void writeVtkFibres(const std::filesystem::path& file, const FibreSet& fibres,
                    VtkEncoding encoding) {
    // Legacy cells are 32-bit ints: "n i0 ... in-1" per fibre.
    constexpr std::size_t LIMIT = std::numeric_limits<std::int32_t>::max();
    if (fibres.vertexCount() + fibres.fibreCount() > LIMIT) {
        throw DataError("cannot write " + file.string() + ": legacy VTK holds at most 2^31-1 " +
                        "points and cells together");
    }
    const bool binary = encoding == VtkEncoding::Binary;
    ByteWriter out;
    const auto count = [&out](std::size_t n) {
        out.number(std::uint64_t{n});
    };
    const auto index = [&](std::size_t i, bool last) {
        if (binary) {
            out.binaryInt32(static_cast<std::int32_t>(i), Endian::Big);
        } else {
            count(i);
            out.text(last ? "\n" : " ");
        }
    };
    const auto real = [&](float value, bool last) {
        if (binary) {
            out.binaryFloat(value, Endian::Big);
        } else {
            out.number(value);
            out.text(last ? "\n" : " ");
        }
    };
    out.text("# vtk DataFile Version 3.0\nMarion centre-lines\n");
    out.text(binary ? "BINARY\n" : "ASCII\n");
    out.text("DATASET POLYDATA\nPOINTS ");
    count(fibres.vertexCount());
    out.text(" float\n");
    fibres.points().forEachBlock([&](std::span<const glm::vec3> block, std::size_t) {
        for (const glm::vec3& p : block) {
            real(p.x, false);
            real(p.y, false);
            real(p.z, true);
        }
    });
    out.text(binary ? "\nLINES " : "LINES ");
    count(fibres.fibreCount());
    out.text(" ");
    count(fibres.fibreCount() + fibres.vertexCount());
    out.text("\n");
    for (const FibreRange& range : fibres.fibres()) {
        index(range.count, range.count == 0);
        for (std::uint32_t i = 0; i < range.count; ++i) {
            index(range.first + i, i + 1 == range.count);
        }
    }
    // Ids as unsigned int, so every 32-bit id survives (a float would not).
    out.text(binary ? "\nCELL_DATA " : "CELL_DATA ");
    count(fibres.fibreCount());
    out.text("\nSCALARS fibre_id unsigned_int 1\nLOOKUP_TABLE default\n");
    for (const FibreRange& range : fibres.fibres()) {
        if (binary) {
            out.binaryUInt32(range.id, Endian::Big);
        } else {
            count(range.id);
            out.text("\n");
        }
    }
    if (fibres.hasRadii()) {
        out.text(binary ? "\nPOINT_DATA " : "POINT_DATA ");
        count(fibres.vertexCount());
        out.text("\nSCALARS radius float 1\nLOOKUP_TABLE default\n");
        fibres.radii().forEachBlock([&](std::span<const float> block, std::size_t) {
            for (const float r : block) {
                real(r, true);
            }
        });
    }
    if (binary) {
        out.text("\n");
    }
    writeFileAtomically(file, out.bytes());
}

FibreSet readFibreText(const std::filesystem::path& file) {
    const std::string text = readFileText(file);
    FibreSet fibres;
    std::vector<glm::vec3> points;
    std::vector<float> radii;
    int columns = 0; // 3 or 4 once the first point decides
    std::size_t fibreLine = 0;
    const auto flush = [&] {
        if (!points.empty()) {
            addFibre(fibres, file, "line " + std::to_string(fibreLine),
                     static_cast<std::uint32_t>(fibres.fibreCount()), points, radii);
        }
        points.clear();
        radii.clear();
    };
    LineReader lines(text);
    for (std::string_view line; lines.next(line);) {
        const std::size_t hash = line.find('#');
        const bool comment = hash != std::string_view::npos;
        std::string_view rest = line.substr(0, hash);
        if (trim(rest).empty()) {
            // A blank line ends a fibre; a comment line does not.
            if (!comment) {
                flush();
            }
            continue;
        }
        std::array<float, 4> values{};
        int count = 0;
        for (std::string_view word = nextWord(rest); !word.empty(); word = nextWord(rest)) {
            if (count == 4) {
                failAtLine(file, lines.number(), "more than 4 columns (x y z [radius])");
            }
            if (const char* why = parseFloat(word, values[static_cast<std::size_t>(count)])) {
                failAtLine(file, lines.number(), excerpt(word) + " " + why);
            }
            ++count;
        }
        if (count < 3) {
            failAtLine(file, lines.number(),
                       "a point needs x y z, this line has " + std::to_string(count) + " columns");
        }
        if (columns == 0) {
            columns = count;
        } else if (count != columns) {
            failAtLine(file, lines.number(),
                       std::to_string(count) + " columns where earlier lines have " +
                           std::to_string(columns) + ": radii must be on every line or none");
        }
        if (count == 4 && values[3] < 0.0f) {
            failAtLine(file, lines.number(),
                       "radius " + excerpt(std::to_string(values[3])) + " is negative");
        }
        if (points.empty()) {
            fibreLine = lines.number();
        }
        points.emplace_back(values[0], values[1], values[2]);
        if (count == 4) {
            radii.push_back(values[3]);
        }
    }
    flush();
    return fibres;
}

void writeFibreText(const std::filesystem::path& file, const FibreSet& fibres) {
    ByteWriter out;
    out.text(fibres.hasRadii() ? "# Marion centre-lines: x y z radius per point"
                               : "# Marion centre-lines: x y z per point");
    out.text(", a blank line between fibres\n");
    bool first = true;
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        const FibreRange& range = fibres.fibres()[f];
        if (range.count == 0) {
            continue;
        }
        if (!first) {
            out.text("\n");
        }
        first = false;
        for (std::uint32_t i = range.first; i < range.first + range.count; ++i) {
            const glm::vec3 p = fibres.points()[i];
            out.number(p.x);
            out.text(" ");
            out.number(p.y);
            out.text(" ");
            out.number(p.z);
            if (fibres.hasRadii()) {
                out.text(" ");
                out.number(fibres.radii()[i]);
            }
            out.text("\n");
        }
    }
    writeFileAtomically(file, out.bytes());
}

} // namespace marion
