// Fuzzes readObj (pipeline/data/include/marion/data/MeshFile.h) with the
// input as an .obj file.
#include "FuzzSupport.h"

#include <marion/data/MeshFile.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static marion::fuzz::InputFile file(".obj");
    const auto& path = file.write(data, size);
    marion::fuzz::expectLoaderErrors("readObj",
                                     [&] { marion::fuzz::checkMesh(marion::readObj(path)); });
    return 0;
}
