#pragma once
// The parts of a legacy VTK POLYDATA file that meshes and centre-lines need,
// read by one parser (VtkReader.cpp) for readVtkMesh and readVtkFibres.
// Format: "VTK User's Guide", 11th ed., "VTK File Formats" (legacy), and
// VTK 9's vtkDataReader for the 5.1 OFFSETS/CONNECTIVITY cell layout.

#include <marion/data/PagedArray.h>

#include <glm/vec3.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace marion::geometryfile {

// One cell section (VERTICES, LINES, POLYGONS, TRIANGLE_STRIPS): cell c holds
// connectivity[offsets[c] .. offsets[c + 1]), indices into the points.
struct VtkCells {
    PagedArray<std::uint32_t> offsets; // count() + 1 entries when present
    PagedArray<std::uint32_t> connectivity;
    std::string where; // where its keyword is, for errors about the section

    [[nodiscard]] std::size_t count() const noexcept {
        return offsets.empty() ? 0 : offsets.size() - 1;
    }
};

struct VtkPolyData {
    PagedArray<glm::vec3> points;
    VtkCells vertices;
    VtkCells lines;
    VtkCells polygons;
    VtkCells strips;
    bool hasNormals = false;
    PagedArray<glm::vec3> normals; // POINT_DATA NORMALS, one per point
    bool hasRadii = false;
    PagedArray<float> radii; // POINT_DATA "radius", or "width" / 2, one per point
    bool hasFibreIds = false;
    PagedArray<std::uint32_t> fibreIds; // CELL_DATA "fibre_id", one per cell of all sections
};

// What the caller will use, so the parser keeps only that (the rest is
// still parsed, so a malformed file fails either way).
enum class VtkUse { Surface, CentreLines };

// The POLYDATA of `file`; throws IoError when it cannot be read and
// DataFileError naming the line (ASCII) or byte (BINARY) where it is malformed.
[[nodiscard]] VtkPolyData readVtkPolyData(const std::filesystem::path& file, VtkUse use);

} // namespace marion::geometryfile
