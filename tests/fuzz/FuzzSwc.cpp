// Fuzzes readSwc (pipeline/data/include/marion/data/FibreFile.h) with the
// input as an .swc file, and readFibreText with the same bytes as a .txt
// file: both are line-oriented columns of numbers.
#include "FuzzSupport.h"

#include <marion/data/FibreFile.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static marion::fuzz::InputFile swc(".swc");
    static marion::fuzz::InputFile text(".txt");
    const auto& swcPath = swc.write(data, size);
    marion::fuzz::expectLoaderErrors("readSwc", [&] {
        const marion::FibreSet fibres = marion::readSwc(swcPath);
        marion::fuzz::checkFibres(fibres);
        marion::fuzz::checkIdsInOrder(fibres);
        marion::fuzz::check(fibres.fibreCount() == 0 || fibres.hasRadii(),
                            "SWC segments have radii");
    });
    const auto& textPath = text.write(data, size);
    marion::fuzz::expectLoaderErrors("readFibreText", [&] {
        const marion::FibreSet fibres = marion::readFibreText(textPath);
        marion::fuzz::checkFibres(fibres);
        marion::fuzz::checkIdsInOrder(fibres);
    });
    return 0;
}
