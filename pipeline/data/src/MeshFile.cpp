#include "GeometryParsing.h"
#include "VtkPolyData.h"

#include <marion/data/MeshFile.h>

namespace marion {

Mesh readMesh(const std::filesystem::path& file) {
    const std::string extension = geometryfile::lowercase(file.extension().string());
    if (extension == ".obj") {
        return readObj(file);
    }
    if (extension == ".ply") {
        return readPly(file);
    }
    if (extension == ".vtk") {
        return readVtkMesh(file);
    }
    throw DataFileError(file.string(), "file name",
                        "extension " + geometryfile::excerpt(extension) +
                            " is not a mesh format Marion reads (.obj, .ply, .vtk)");
}

Mesh readVtkMesh(const std::filesystem::path& file) {
    using namespace geometryfile;
    VtkPolyData data = readVtkPolyData(file, VtkUse::Surface);
    if (data.polygons.count() + data.strips.count() == 0 && data.lines.count() > 0) {
        throw DataFileError(file.string(), data.lines.where,
                            "the file holds centre-lines (LINES) but no surface (POLYGONS or "
                            "TRIANGLE_STRIPS); read it as fibres");
    }
    Mesh mesh;
    mesh.positions = std::move(data.points);
    if (data.hasNormals) {
        mesh.normals = std::move(data.normals);
    }
    const VtkCells& polygons = data.polygons;
    for (std::size_t c = 0; c < polygons.count(); ++c) {
        const std::uint32_t first = polygons.offsets[c];
        for (std::uint32_t i = first + 1; i + 1 < polygons.offsets[c + 1]; ++i) {
            mesh.indices.push_back(polygons.connectivity[first]);
            mesh.indices.push_back(polygons.connectivity[i]);
            mesh.indices.push_back(polygons.connectivity[i + 1]);
        }
    }
    // A strip's triangle k is (k, k+1, k+2), every odd one reversed so that
    // all keep the first one's winding (VTK's vtkTriangleStrip).
    const VtkCells& strips = data.strips;
    for (std::size_t c = 0; c < strips.count(); ++c) {
        const std::uint32_t first = strips.offsets[c];
        for (std::uint32_t i = first; i + 2 < strips.offsets[c + 1]; ++i) {
            const bool odd = (i - first) % 2 == 1;
            mesh.indices.push_back(strips.connectivity[odd ? i + 1 : i]);
            mesh.indices.push_back(strips.connectivity[odd ? i : i + 1]);
            mesh.indices.push_back(strips.connectivity[i + 2]);
        }
    }
    return mesh;
}

} // namespace marion
