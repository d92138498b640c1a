// marion-data: inspects (and, with the cell-data stage, loads and processes)
// the datasets a scene renders. For now it describes the built-in meshes.

#include <marion/core/Error.h>
#include <marion/data/Mesh.h>

#include <boost/program_options.hpp>

#include <cstdio>
#include <iostream>
#include <string>

namespace po = boost::program_options;

int main(int argc, char** argv) {
    int subdivisions = 5;
    po::options_description description(
        "marion-data: describe Marion's datasets\n\n"
        "  marion-data --sphere [--subdivisions N]   statistics of the built-in sphere mesh\n\n"
        "Options");
    // clang-format off
    description.add_options()
        ("help,h", "show this help and exit")
        ("sphere", "describe the built-in icosphere")
        ("subdivisions", po::value(&subdivisions)->default_value(subdivisions), "tessellation level, 0..8");
    // clang-format on
    po::variables_map values;
    try {
        po::store(po::parse_command_line(argc, argv, description), values);
        po::notify(values);
    } catch (const po::error& error) {
        std::cerr << "marion-data: " << error.what() << "\n(see marion-data --help)\n";
        return 2;
    }
    if (values.count("help") != 0 || values.count("sphere") == 0) {
        std::cout << description << "\n";
        return values.count("help") != 0 ? 0 : 2;
    }
    if (subdivisions < 0 || subdivisions > 8) {
        std::cerr << "marion-data: --subdivisions must be 0..8, not " << subdivisions << "\n";
        return 2;
    }
    const marion::Mesh mesh = marion::makeIcosphere(subdivisions);
    const marion::Bounds bounds = mesh.bounds();
    std::cout << "icosphere, " << subdivisions << " subdivisions\n"
              << "  vertices   " << mesh.vertexCount() << "\n"
              << "  triangles  " << mesh.triangleCount() << "\n"
              << "  bounds     [" << bounds.min.x << ", " << bounds.min.y << ", " << bounds.min.z
              << "] .. [" << bounds.max.x << ", " << bounds.max.y << ", " << bounds.max.z << "]\n"
              << "  chord error " << marion::icosphereChordError(subdivisions)
              << " of the radius\n";
    return 0;
}
