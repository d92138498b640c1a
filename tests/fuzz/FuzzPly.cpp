// Fuzzes readPly (pipeline/data/include/marion/data/MeshFile.h) with the
// input as a .ply file: ascii and both binary encodings.
#include "FuzzSupport.h"

#include <marion/data/MeshFile.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static marion::fuzz::InputFile file(".ply");
    const auto& path = file.write(data, size);
    marion::fuzz::expectLoaderErrors("readPly",
                                     [&] { marion::fuzz::checkMesh(marion::readPly(path)); });
    return 0;
}
