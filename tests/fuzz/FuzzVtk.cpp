// Fuzzes both legacy VTK POLYDATA readers with the input as a .vtk file:
// readVtkMesh (MeshFile.h) and readVtkFibres (FibreFile.h) share the parser
// but ask it for different cells, so every input goes through both.
#include "FuzzSupport.h"

#include <marion/data/FibreFile.h>
#include <marion/data/MeshFile.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static marion::fuzz::InputFile file(".vtk");
    const auto& path = file.write(data, size);
    marion::fuzz::expectLoaderErrors("readVtkMesh",
                                     [&] { marion::fuzz::checkMesh(marion::readVtkMesh(path)); });
    marion::fuzz::expectLoaderErrors(
        "readVtkFibres", [&] { marion::fuzz::checkFibres(marion::readVtkFibres(path)); });
    return 0;
}
