// marion-render: renders frames headless and writes them as images; figures
// for papers and offline animations come from here. Without a manifest it
// renders the built-in cell. It is a scene host: the data scene loads and
// processes the cell, the render scene renders it (both plugins, scenes/).

#include <marion/codec/ImageCodec.h>
#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/core/Logging.h>
#include <marion/data/ProcessedCache.h>
#include <marion/gl/Context.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scene/FrameRenderer.h>
#include <marion/scene/PresetFolder.h>
#include <marion/scene/QualityPreset.h>
#include <marion/scene/ScenePlugin.h>
#include <marion/scene/SphereScene.h>
#include <marion/scene/Story.h>

#include <boost/program_options.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <spawn.h>
#include <stdexcept>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace po = boost::program_options;

namespace {

struct Options {
    int width = 640;
    int height = 360;
    std::filesystem::path out;
    int quality = 90;
    bool qualityGiven = false; // --quality on the command line, over a preset's
    std::optional<marion::QualityPreset> preset;
    std::optional<int> device;
    std::filesystem::path shaderDir;
    std::string logLevel;
    bool sphere = false;
    int subdivisions = marion::SphereScene::AUTO_SUBDIVISIONS;
    std::filesystem::path manifest; // empty: the built-in cell
    std::filesystem::path cacheDir; // empty: no cache
    std::vector<std::string> settings;
    std::optional<glm::vec3> eye;
    std::optional<glm::vec3> target;
    std::optional<glm::vec3> up;
    float fovDeg = 40.0f;
    std::filesystem::path report;
    int frames =
        1; // the same frame rendered this many times; the report averages all but the first
    bool listParameters = false;
    std::filesystem::path dataScene;
    std::filesystem::path renderScene;
    std::filesystem::path story;   // empty: one frame
    std::filesystem::path presets; // the story's presets; default: the story's folder
    double fps = 30.0;
    std::string format = "png";
    bool video = true;
};

extern "C" char** environ;

// Runs a program found on PATH with `arguments`; its exit code, or -1 when
// it could not be started.
int runProgram(const std::vector<std::string>& arguments) {
    std::vector<char*> argv;
    for (const std::string& argument : arguments) {
        argv.push_back(const_cast<char*>(argument.c_str()));
    }
    argv.push_back(nullptr);
    pid_t pid = 0;
    if (posix_spawnp(&pid, argv[0], nullptr, nullptr, argv.data(), environ) != 0) {
        return -1;
    }
    int status = 0;
    if (waitpid(pid, &status, 0) < 0) {
        return -1;
    }
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

bool onPath(const std::string& program) {
    const char* path = std::getenv("PATH");
    std::string_view rest = path != nullptr ? path : "";
    while (!rest.empty()) {
        const std::size_t colon = rest.find(':');
        const std::filesystem::path candidate =
            std::filesystem::path(rest.substr(0, colon)) / program;
        if (access(candidate.c_str(), X_OK) == 0) {
            return true;
        }
        rest = colon == std::string_view::npos ? std::string_view() : rest.substr(colon + 1);
    }
    return false;
}

// The story of `options`, read with the presets folder it belongs to
// (PresetFolder: its view presets, and any other stories there), checked
// against `schema`; a folder with a file that does not load is refused.
marion::Story readStory(const Options& options,
                        const std::shared_ptr<const marion::ParameterSchema>& schema) {
    std::filesystem::path storyFolder = options.story.parent_path();
    if (storyFolder.empty()) {
        storyFolder = ".";
    }
    const std::filesystem::path folder = options.presets.empty() ? storyFolder : options.presets;
    const marion::PresetFolder presets = marion::PresetFolder::read(folder, schema);
    presets.throwOnErrors();
    std::error_code error;
    if (std::filesystem::equivalent(storyFolder, folder, error)) {
        if (const marion::Story* story = presets.storyOfFile(options.story.filename().string())) {
            return *story;
        }
    }
    // A story kept outside its presets' folder (--presets), or a file of it
    // that is not a story: parsed here, saying why.
    return marion::Story::parse(marion::readFileText(options.story), presets.views(), schema,
                                options.story.string());
}

// The story frame's values in a ParameterSet of the renderer's schema.
marion::ParameterSet toRenderer(const marion::ParameterSet& values,
                                marion::SceneRenderer& renderer) {
    marion::ParameterSet parameters = renderer.defaults();
    for (const marion::ParameterSpec& spec : parameters.schema().specs()) {
        if (values.schema().find(spec.name) == nullptr) {
            continue;
        }
        switch (spec.type) {
        case marion::ParameterType::Bool:
            parameters.set(spec.name, values.flag(spec.name));
            break;
        case marion::ParameterType::Colour:
            parameters.set(spec.name, values.colour(spec.name));
            break;
        case marion::ParameterType::Number:
        case marion::ParameterType::Integer:
            parameters.set(spec.name, values.number(spec.name));
            break;
        }
    }
    return parameters;
}

// The JPEG quality of `frame`: --quality when given, else its preset's.
int jpegQuality(const Options& options, const marion::RenderedFrame& frame) {
    return options.qualityGiven ? options.quality : frame.jpegQuality.value_or(options.quality);
}

// Every frame of the story at --fps into the folder --out, then an MP4 of
// them through ffmpeg when it is installed.
void renderStory(const Options& options, const marion::Story& story,
                 marion::SceneRenderer& renderer, marion::FrameRenderer& frameRenderer) {
    std::filesystem::create_directories(options.out);
    const auto frames = static_cast<int>(std::floor(story.duration() * options.fps + 1e-9)) + 1;
    const auto start = std::chrono::steady_clock::now();
    marion::PixelReadback readback(1);
    char name[32];
    for (int i = 0; i < frames; ++i) {
        const marion::StoryFrame frame = story.evaluate(i / options.fps);
        const marion::RenderedFrame rendered =
            frameRenderer.render({{options.width, options.height}, frame.camera, options.preset},
                                 toRenderer(frame.parameters, renderer));
        std::snprintf(name, sizeof name, "frame-%05d.%s", i, options.format.c_str());
        const auto ticket = readback.start(*rendered.target);
        marion::writeImageFile(options.out / name, readback.wait(ticket),
                               {.quality = jpegQuality(options, rendered)});
        readback.release(ticket);
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        const int done = i + 1;
        const int bar = done * 30 / frames;
        std::fprintf(stderr, "\r%s [%s%s] %d/%d frames, %.2f s/frame, %.0f s left",
                     story.name().c_str(), std::string(static_cast<std::size_t>(bar), '#').c_str(),
                     std::string(static_cast<std::size_t>(30 - bar), ' ').c_str(), done, frames,
                     seconds / done, seconds / done * (frames - done));
    }
    std::fprintf(stderr, "\n");
    std::cout << "wrote " << frames << " frames of \"" << story.name() << "\" (" << story.duration()
              << " s at " << options.fps << " fps) to " << options.out.string() << "\n";
    if (!options.video) {
        return;
    }
    if (!onPath("ffmpeg")) {
        std::cout << "no ffmpeg on PATH: no MP4 (the frames are there)\n";
        return;
    }
    const std::filesystem::path video = options.out / (story.name() + ".mp4");
    char rate[32];
    std::snprintf(rate, sizeof rate, "%g", options.fps);
    // Even sizes for yuv420p.
    const int code = runProgram({"ffmpeg", "-y", "-loglevel", "error", "-framerate", rate, "-i",
                                 (options.out / ("frame-%05d." + options.format)).string(), "-vf",
                                 "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt",
                                 "yuv420p", "-movflags", "+faststart", video.string()});
    if (code != 0) {
        throw marion::Error("ffmpeg failed (exit " + std::to_string(code) + ") making " +
                            video.string());
    }
    std::cout << "wrote " << video.string() << "\n";
}

struct Scenes {
    std::shared_ptr<const marion::DataScene> data;
    std::shared_ptr<const marion::RenderScene> render;
};

Scenes loadScenes(const Options& options) {
    // Loaded in place: this host does not reload them.
    return {marion::ScenePlugin::load(options.dataScene)->dataScene(),
            marion::ScenePlugin::load(options.renderScene)->renderScene()};
}

glm::vec3 parseVector(const std::string& option, const std::string& text) {
    glm::vec3 v(0.0f);
    std::string_view rest(text);
    for (int i = 0; i < 3; ++i) {
        const std::size_t comma = rest.find(',');
        const std::string_view item = rest.substr(0, comma);
        const char* end = item.data() + item.size();
        const auto [ptr, ec] = std::from_chars(item.data(), end, v[i]);
        if (ec != std::errc{} || ptr != end || (i < 2) == (comma == std::string_view::npos)) {
            throw po::error("--" + option + " must be three numbers X,Y,Z, not '" + text + "'");
        }
        rest = comma == std::string_view::npos ? std::string_view() : rest.substr(comma + 1);
    }
    return v;
}

void writeText(const std::filesystem::path& path, const std::string& text) {
    marion::writeFileAtomically(path,
                                {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
}

void writeFrame(const Options& options, const marion::RenderTarget& frame, int quality) {
    marion::PixelReadback readback(1);
    const auto ticket = readback.start(frame);
    marion::writeImageFile(options.out, readback.wait(ticket), {.quality = quality});
    readback.release(ticket);
}

// The render parameters of the manifest's layers as JSON (no processing and
// no GL: the schema depends only on the layers' names and kinds).
int listParameters(const Options& options) {
    const Scenes scenes = loadScenes(options);
    const auto layers = scenes.data->layers({options.manifest, {}});
    std::cout << scenes.render->schema(*layers)->toJson() << "\n";
    return 0;
}

int run(const Options& options) {
    marion::configureLogging(options.logLevel);
    if (options.listParameters) {
        return listParameters(options);
    }
    // Checked before any GL work, so a typo costs no context creation.
    if (options.quality < 1 || options.quality > 100) {
        throw marion::ConfigError("--quality must be 1..100, not " +
                                  std::to_string(options.quality));
    }
    if (options.sphere && options.preset) {
        throw marion::ConfigError("--preset sets a cell's render parameters; the sphere has none");
    }
    if (!options.story.empty()) {
        if (!(std::isfinite(options.fps) && options.fps > 0.0 && options.fps <= 240.0)) {
            throw marion::ConfigError("--fps must be in (0, 240], not " +
                                      std::to_string(options.fps));
        }
        if (options.format != "png" && options.format != "jpg") {
            throw marion::ConfigError("--format must be png or jpg, not \"" + options.format +
                                      "\"");
        }
    }
    // The scenes, and a story with its presets, are loaded and checked
    // before any data or GL work.
    std::optional<Scenes> scenes;
    std::optional<marion::Story> story;
    if (!options.sphere) {
        scenes = loadScenes(options);
        if (!options.story.empty()) {
            story = readStory(
                options, scenes->render->schema(*scenes->data->layers({options.manifest, {}})));
        }
    }
    marion::Context context({.device = options.device, .debug = std::nullopt});
    spdlog::info("rendering on device {}: {}", context.device().index, context.device().renderer);
    marion::ResourceManager resources(marion::ShaderLibrary(
        options.shaderDir.empty() ? marion::ShaderLibrary::defaultRoot() : options.shaderDir));

    if (options.sphere) {
        marion::SphereScene scene(resources, options.subdivisions);
        writeFrame(
            options,
            scene.render({{options.width, options.height}, marion::SphereScene::defaultCamera()}),
            options.quality);
    } else {
        std::shared_ptr<const marion::CellData> cell =
            scenes->data->load({options.manifest, options.cacheDir});
        const std::unique_ptr<marion::SceneRenderer> renderer =
            scenes->render->createRenderer(resources, cell);
        marion::SceneRenderer& scene = *renderer;
        // What marion-server renders with: presets, scaling, framing.
        marion::FrameRenderer frameRenderer(scene, *cell, options.fovDeg);
        if (story) {
            renderStory(options, *story, scene, frameRenderer);
            return 0;
        }
        marion::ParameterSet parameters = scene.defaults();
        for (const std::string& setting : options.settings) {
            const std::size_t equals = setting.find('=');
            if (equals == std::string::npos) {
                throw marion::ConfigError("--set needs NAME=VALUE, not \"" + setting + "\"");
            }
            parameters.setFromString(setting.substr(0, equals), setting.substr(equals + 1));
        }
        const marion::Extent size{options.width, options.height};
        marion::Camera camera = frameRenderer.framingCamera(size);
        if (options.eye) {
            camera.eye = *options.eye;
        }
        if (options.target) {
            camera.target = *options.target;
        }
        if (options.up) {
            camera.up = *options.up;
        }
        // The first frame uploads the data and compiles the programs; with
        // --frames N > 1 the report is the mean of the other N - 1.
        marion::FrameReport report;
        std::vector<double> passMs;
        double totalMs = 0.0;
        marion::RenderedFrame frame;
        for (int i = 0; i < options.frames; ++i) {
            frame = frameRenderer.render({size, camera, options.preset}, parameters, &report);
            if (i == 0) {
                passMs.assign(report.passes.size(), 0.0);
                continue;
            }
            if (report.passes.size() != passMs.size()) {
                throw std::logic_error("the same frame ran a different pass list");
            }
            for (std::size_t p = 0; p < passMs.size(); ++p) {
                // Unmeasured (< 0) in any frame stays unmeasured.
                passMs[p] = passMs[p] < 0.0 || report.passes[p].gpuMs < 0.0
                                ? -1.0
                                : passMs[p] + report.passes[p].gpuMs;
            }
            totalMs += report.totalGpuMs;
        }
        if (options.frames > 1) {
            const double n = options.frames - 1;
            for (std::size_t p = 0; p < passMs.size(); ++p) {
                report.passes[p].gpuMs = passMs[p] < 0.0 ? -1.0 : passMs[p] / n;
            }
            report.totalGpuMs = totalMs / n;
        }
        writeFrame(options, *frame.target, jpegQuality(options, frame));
        if (!options.report.empty()) {
            // The camera too, so another renderer can be given the same view
            // (bench/vtk/compare.sh).
            nlohmann::json json = nlohmann::json::parse(report.toJson());
            json["camera"] = {{"eye", {camera.eye.x, camera.eye.y, camera.eye.z}},
                              {"target", {camera.target.x, camera.target.y, camera.target.z}},
                              {"up", {camera.up.x, camera.up.y, camera.up.z}},
                              {"fov_deg", camera.fovDeg}};
            writeText(options.report, json.dump(2));
        }
    }
    std::cout << "wrote " << options.out.string() << " (" << options.width << "x" << options.height
              << ")\n";
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    Options options;
    po::options_description description(
        "marion-render: render a frame headless into an image\n\n"
        "  marion-render --out cell.jpg                       the built-in cell, framed\n"
        "  marion-render --manifest cell.json --set mitochondria.visible=false --out cell.png\n"
        "  marion-render --sphere --out sphere.jpg            the first-frame sphere\n\n"
        "Options");
    int device = -1;
    std::string out;
    std::string shaderDir;
    std::string subdivisions = "auto";
    std::string manifest;
    std::string cacheDir;
    std::string eye;
    std::string target;
    std::string up;
    std::string report;
    std::string dataScene;
    std::string renderScene;
    std::string story;
    std::string presets;
    std::string preset;
    // clang-format off
    description.add_options()
        ("help,h", "show this help and exit")
        ("out,o", po::value(&out), "output image; .jpg, .jpeg or .png (required unless --list-parameters)")
        ("list-parameters", "print the cell's render parameters (name, type, range, default, group, description) as JSON and exit")
        ("width", po::value(&options.width)->default_value(options.width), "frame width in pixels")
        ("height", po::value(&options.height)->default_value(options.height), "frame height in pixels")
        ("quality", po::value(&options.quality)->default_value(options.quality), "JPEG quality, 1..100; default with --preset: the preset's")
        ("preset", po::value(&preset),
         "quality preset low, medium or high: render what marion-server sends for it (at the preset's resolution scale, scaled up to --width x --height, with its sample counts, volume step and JPEG quality)")
        ("manifest", po::value(&manifest), "the cell's manifest (docs/manifest.md); default: the built-in cell")
        ("set", po::value(&options.settings)->composing(),
         "NAME=VALUE for a render parameter, e.g. mitochondria.visible=false or effects.fog=0.3 (repeatable)")
        ("camera-eye", po::value(&eye), "camera position X,Y,Z in µm; default: framing the cell")
        ("camera-target", po::value(&target), "point looked at X,Y,Z in µm; default: the cell's centre")
        ("camera-up", po::value(&up), "up direction X,Y,Z; default 0,0,1")
        ("fov", po::value(&options.fovDeg)->default_value(options.fovDeg), "vertical field of view in degrees")
        ("report", po::value(&report), "write the executed passes with GPU times as JSON")
        ("frames", po::value(&options.frames)->default_value(options.frames),
         "render the frame N times; the report is the mean of all but the first (uploads, compiles)")
        ("cache-dir", po::value(&cacheDir), "processed-data cache; default $MARION_CACHE_DIR or ~/.cache/marion")
        ("no-cache", "process the cell without reading or writing the cache")
        ("data-scene", po::value(&dataScene), ("data scene plugin; default: " + marion::ScenePlugin::defaultDataScene().string() + " ($MARION_SCENE_DIR names another folder)").c_str())
        ("render-scene", po::value(&renderScene), ("render scene plugin; default: " + marion::ScenePlugin::defaultRenderScene().string()).c_str())
        ("story", po::value(&story), "render every frame of a story script (JSON, docs/stories.md) into the folder --out, and an MP4 of them through ffmpeg when it is installed")
        ("presets", po::value(&presets), "the story's view presets (*.json); default: the story's folder")
        ("fps", po::value(&options.fps)->default_value(options.fps), "story frames per second")
        ("format", po::value(&options.format)->default_value(options.format), "story frames as png or jpg")
        ("no-video", "story: write the frames only, no MP4")
        ("sphere", "render the first-frame sphere instead of a cell")
        ("subdivisions", po::value(&subdivisions)->default_value(subdivisions),
         "sphere tessellation level 0..8, or auto: as fine as the frame size needs")
        ("device", po::value(&device),
         "EGL device index (see marion-server --list-devices); default: first GPU, else software")
        ("shader-dir", po::value(&shaderDir), "GLSL folder; default $MARION_SHADER_DIR or the built-in one")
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
        options.shaderDir = shaderDir;
        options.sphere = values.count("sphere") != 0;
        options.manifest = manifest;
        options.report = report;
        options.qualityGiven = !values["quality"].defaulted();
        if (!preset.empty()) {
            try {
                options.preset = marion::parseQualityPreset(preset);
            } catch (const marion::ConfigError& error) {
                throw po::error(std::string("--preset: ") + error.what());
            }
        }
        if (options.frames < 1 || options.frames > 10000) {
            throw po::error("--frames must be 1..10000, not " + std::to_string(options.frames));
        }
        options.listParameters = values.count("list-parameters") != 0;
        options.story = story;
        options.presets = presets;
        options.video = values.count("no-video") == 0;
        options.dataScene = dataScene.empty() ? marion::ScenePlugin::defaultDataScene()
                                              : std::filesystem::path(dataScene);
        options.renderScene = renderScene.empty() ? marion::ScenePlugin::defaultRenderScene()
                                                  : std::filesystem::path(renderScene);
        if (out.empty() && !options.listParameters) {
            throw po::error("the option '--out' is required");
        }
        if (values.count("no-cache") == 0) {
            options.cacheDir = cacheDir.empty() ? marion::ProcessedCache::defaultDirectory()
                                                : std::filesystem::path(cacheDir);
        }
        if (!eye.empty()) {
            options.eye = parseVector("camera-eye", eye);
        }
        if (!target.empty()) {
            options.target = parseVector("camera-target", target);
        }
        if (!up.empty()) {
            options.up = parseVector("camera-up", up);
        }
        if (subdivisions != "auto") {
            const char* end = subdivisions.data() + subdivisions.size();
            const auto parsed = std::from_chars(subdivisions.data(), end, options.subdivisions);
            if (parsed.ec != std::errc{} || parsed.ptr != end) {
                throw po::error("--subdivisions must be auto or a number 0..8, not '" +
                                subdivisions + "'");
            }
        }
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
