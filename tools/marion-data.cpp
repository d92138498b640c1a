// marion-data: the data scene on the command line. Loads a cell (a manifest
// or the built-in one), runs every layer's recipe through the processed-data
// cache, and writes what a biologist checks: a PLY mesh per surface layer, a
// VTK centre-line file per fibre layer, and summary.json.

#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/core/Logging.h>
#include <marion/data/BuiltinCell.h>
#include <marion/data/FibreFile.h>
#include <marion/data/Manifest.h>
#include <marion/data/Mesh.h>
#include <marion/data/MeshFile.h>
#include <marion/data/ProcessedCache.h>
#include <marion/processing/CellProcessing.h>

#include <boost/program_options.hpp>

#include <cstdio>
#include <iomanip>
#include <iostream>
#include <memory>
#include <string>

namespace po = boost::program_options;

namespace {

int describeSphere(int subdivisions) {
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

int process(const marion::Manifest& manifest, const std::filesystem::path& out,
            const std::filesystem::path& cacheDir) {
    std::unique_ptr<marion::ProcessedCache> cache;
    if (!cacheDir.empty()) {
        cache = std::make_unique<marion::ProcessedCache>(cacheDir);
    }
    marion::CellReport report;
    const std::unique_ptr<marion::CellData> cell =
        marion::processCell(manifest, cache.get(), &report);

    std::error_code ec;
    std::filesystem::create_directories(out, ec);
    if (ec) {
        throw marion::IoError("cannot create " + out.string() + ": " + ec.message());
    }
    for (const marion::CellLayer& layer : cell->layers) {
        if (layer.mesh) {
            marion::writePly(out / (layer.name + ".ply"), *layer.mesh);
        } else if (layer.fibres) {
            marion::writeVtkFibres(out / (layer.name + ".vtk"), *layer.fibres);
        }
    }
    const std::string summary = marion::summarizeCell(*cell);
    marion::writeFileAtomically(
        out / "summary.json",
        {reinterpret_cast<const std::uint8_t*>(summary.data()), summary.size()});
    std::cout << "cell \"" << cell->name << "\" in " << std::fixed << std::setprecision(2)
              << report.seconds << " s\n";
    for (const marion::LayerReport& layer : report.layers) {
        std::cout << "  " << std::left << std::setw(16) << layer.name
                  << (layer.fromCache ? "from cache"
                                      : std::to_string(layer.seconds).substr(0, 5) + " s")
                  << "\n";
    }
    std::cout << "wrote " << (out / "summary.json").string() << "\n";
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    int subdivisions = 5;
    std::string manifestFile;
    std::string out;
    std::string cacheDir;
    std::string logLevel;
    po::options_description description(
        "marion-data: load and process a cell, write its meshes, centre-lines and summary\n\n"
        "  marion-data --manifest cell.json --out DIR   process a manifest (docs/manifest.md)\n"
        "  marion-data --builtin --out DIR              process the built-in cell\n"
        "  marion-data --sphere [--subdivisions N]      describe the built-in sphere mesh\n\n"
        "Options");
    // clang-format off
    description.add_options()
        ("help,h", "show this help and exit")
        ("manifest", po::value(&manifestFile), "the cell's manifest (JSON)")
        ("builtin", "the built-in procedural cell")
        ("out,o", po::value(&out), "folder for <layer>.ply, <layer>.vtk and summary.json")
        ("cache-dir", po::value(&cacheDir),
         "processed-data cache; default $MARION_CACHE_DIR, $XDG_CACHE_HOME/marion or ~/.cache/marion")
        ("no-cache", "process everything, read and write no cache")
        ("sphere", "describe the built-in icosphere")
        ("subdivisions", po::value(&subdivisions)->default_value(subdivisions), "tessellation level, 0..8")
        ("log-level", po::value(&logLevel), "trace, debug, info, warn, error or off");
    // clang-format on
    po::variables_map values;
    try {
        po::store(po::parse_command_line(argc, argv, description), values);
        po::notify(values);
    } catch (const po::error& error) {
        std::cerr << "marion-data: " << error.what() << "\n(see marion-data --help)\n";
        return 2;
    }
    if (values.count("help") != 0) {
        std::cout << description << "\n";
        return 0;
    }
    if (values.count("sphere") != 0) {
        return describeSphere(subdivisions);
    }
    const bool builtin = values.count("builtin") != 0;
    if (builtin == !manifestFile.empty() || out.empty()) {
        std::cerr << "marion-data: give --out DIR and one of --manifest FILE or --builtin\n"
                     "(see marion-data --help)\n";
        return 2;
    }
    try {
        marion::configureLogging(logLevel);
        const std::filesystem::path cache =
            values.count("no-cache") != 0
                ? std::filesystem::path()
                : (cacheDir.empty() ? marion::ProcessedCache::defaultDirectory()
                                    : std::filesystem::path(cacheDir));
        const marion::Manifest manifest =
            builtin ? marion::makeBuiltinCell().manifest : marion::readManifest(manifestFile);
        return process(manifest, out, cache);
    } catch (const marion::Error& error) {
        std::cerr << "marion-data: " << error.what() << "\n";
        return 1;
    }
}
