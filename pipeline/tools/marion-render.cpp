// marion-render: renders frames headless and writes them as images; figures
// for papers and offline animations come from here.

#include <marion/core/Context.h>
#include <marion/core/Error.h>
#include <marion/core/ImageCodec.h>
#include <marion/core/Logging.h>
#include <marion/core/PixelReadback.h>
#include <marion/core/ResourceManager.h>
#include <marion/scene/SphereScene.h>

#include <boost/program_options.hpp>
#include <spdlog/spdlog.h>

#include <charconv>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>

namespace po = boost::program_options;

namespace {

struct Options {
    int width = 640;
    int height = 360;
    std::filesystem::path out;
    int quality = 90;
    std::optional<int> device;
    std::filesystem::path shaderDir;
    int subdivisions = marion::SphereScene::AUTO_SUBDIVISIONS;
    std::string logLevel;
};

int run(const Options& options) {
    marion::configureLogging(options.logLevel);
    // Checked before any GL work, so a typo costs no context creation.
    if (options.quality < 1 || options.quality > 100) {
        throw marion::ConfigError("--quality must be 1..100, not " +
                                  std::to_string(options.quality));
    }
    marion::Context context({.device = options.device, .debug = std::nullopt});
    spdlog::info("rendering on device {}: {}", context.device().index, context.device().renderer);
    marion::ResourceManager resources(marion::ShaderLibrary(
        options.shaderDir.empty() ? marion::ShaderLibrary::defaultRoot() : options.shaderDir));
    marion::SphereScene scene(resources, options.subdivisions);

    const marion::RenderTarget& frame =
        scene.render({{options.width, options.height}, marion::SphereScene::defaultCamera()});
    marion::PixelReadback readback(1);
    const auto ticket = readback.start(frame);
    const marion::ImageView pixels = readback.wait(ticket);
    marion::writeImageFile(options.out, pixels, {.quality = options.quality});
    readback.release(ticket);
    std::cout << "wrote " << options.out.string() << " (" << options.width << "x" << options.height
              << ")\n";
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    Options options;
    po::options_description description("marion-render: render a frame headless into an image\n\n"
                                        "Options");
    int device = -1;
    std::string out;
    std::string shaderDir;
    std::string subdivisions = "auto";
    // clang-format off
    description.add_options()
        ("help,h", "show this help and exit")
        ("out,o", po::value(&out)->required(), "output image; .jpg, .jpeg or .png")
        ("width", po::value(&options.width)->default_value(options.width), "frame width in pixels")
        ("height", po::value(&options.height)->default_value(options.height), "frame height in pixels")
        ("quality", po::value(&options.quality)->default_value(options.quality), "JPEG quality, 1..100")
        ("device", po::value(&device),
         "EGL device index (see marion-server --list-devices); default: first GPU, else software")
        ("shader-dir", po::value(&shaderDir), "GLSL folder; default $MARION_SHADER_DIR or the built-in one")
        ("subdivisions", po::value(&subdivisions)->default_value(subdivisions),
         "sphere tessellation level 0..8, or auto: as fine as the frame size needs")
        ("log-level", po::value(&options.logLevel),
         "trace, debug, info, warn, error or off (default $MARION_LOG_LEVEL or info)");
    // clang-format on
    try {
        po::variables_map values;
        po::store(po::parse_command_line(argc, argv, description), values);
        if (values.count("help") != 0) {
            std::cout << description << "\n";
            return 0;
        }
        po::notify(values);
        if (values.count("device") != 0) {
            options.device = device;
        }
        options.out = out;
        if (subdivisions != "auto") {
            const char* end = subdivisions.data() + subdivisions.size();
            const auto parsed = std::from_chars(subdivisions.data(), end, options.subdivisions);
            if (parsed.ec != std::errc{} || parsed.ptr != end) {
                throw po::error("--subdivisions must be auto or a number 0..8, not '" +
                                subdivisions + "'");
            }
        }
        options.shaderDir = shaderDir;
    } catch (const po::error& error) {
        std::cerr << "marion-render: " << error.what() << "\n(see marion-render --help)\n";
        return 2;
    }
    try {
        return run(options);
    } catch (const marion::Error& error) {
        std::cerr << "marion-render: " << error.what() << "\n";
        return 1;
    }
}
