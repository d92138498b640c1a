// marion-quality-study: what accuracy costs in time. For every quality knob
// (resolution, volume step, ambient-occlusion samples, depth-of-field
// samples, fibre blur radius, JPEG quality) it renders the cell from fixed
// viewpoints with that knob lowered and every other knob at its reference,
// measures the time per frame (median of --repeats renders, read back) and
// the error against the reference frame (PSNR and SSIM), then does the same
// for the quality presets. Writes one CSV row per knob value:
//   knob,value,frame_ms,psnr_db,ssim,bytes
// bench/quality/plot_quality.py draws error against time per knob.
//
//   marion-quality-study --out DIR [--cell builtin|cell06|MANIFEST]
//                        [--width 1280 --height 720] [--repeats 5] [--views 3]
//                        [--only KNOB]

#include "../support/StudyCell.h"
#include "../support/StudyOptions.h"

#include <marion/codec/ImageCodec.h>
#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/core/Image.h>
#include <marion/gl/Context.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scene/QualityPreset.h>
#include <marion/scenes/CellScene.h>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <string>
#include <variant>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;

struct Options : marion::bench::StudyOptions {
    std::string only; // measure only this knob ("preset", "jpeg_quality", ...)
};

// What one frame of the study is rendered with.
struct Setting {
    float resolutionScale = 1.0f;
    int jpegQuality = 0; // 0: compare the raw frame
    std::vector<std::pair<std::string, std::string>> parameters;
};

struct Measurement {
    double frameMs = 0.0; // render + read-back (+ JPEG encode when set)
    double psnr = 0.0;
    double ssim = 0.0;
    double bytes = 0.0; // JPEG bytes, or 0
};

// Bilinear up-scaling of an RGBA8 image to `size`, as a browser scales a
// smaller frame to the screen.
marion::Image upscale(const marion::ImageView& small, marion::Extent size) {
    marion::Image out(size.width, size.height, marion::PixelFormat::RGBA8);
    if (small.width == size.width && small.height == size.height) {
        return marion::Image::copyOf(small);
    }
    const float sx = static_cast<float>(small.width) / static_cast<float>(size.width);
    const float sy = static_cast<float>(small.height) / static_cast<float>(size.height);
    for (int y = 0; y < size.height; ++y) {
        const float fy = std::clamp((static_cast<float>(y) + 0.5f) * sy - 0.5f, 0.0f,
                                    static_cast<float>(small.height - 1));
        const int y0 = static_cast<int>(fy);
        const int y1 = std::min(y0 + 1, small.height - 1);
        const float wy = fy - static_cast<float>(y0);
        for (int x = 0; x < size.width; ++x) {
            const float fx = std::clamp((static_cast<float>(x) + 0.5f) * sx - 0.5f, 0.0f,
                                        static_cast<float>(small.width - 1));
            const int x0 = static_cast<int>(fx);
            const int x1 = std::min(x0 + 1, small.width - 1);
            const float wx = fx - static_cast<float>(x0);
            for (int c = 0; c < 4; ++c) {
                const float top =
                    (1.0f - wx) * small.pixel(x0, y0)[c] + wx * small.pixel(x1, y0)[c];
                const float bottom =
                    (1.0f - wx) * small.pixel(x0, y1)[c] + wx * small.pixel(x1, y1)[c];
                out.pixel(x, y)[c] =
                    static_cast<std::uint8_t>(std::lround((1.0f - wy) * top + wy * bottom));
            }
        }
    }
    return out;
}

class Study {
public:
    Study(const Options& options, std::shared_ptr<const marion::CellData> cell)
        : mOptions(options)
        , mCell(std::move(cell))
        , mResources(marion::ShaderLibrary(marion::ShaderLibrary::defaultRoot()))
        , mScene(mResources, mCell) {
        // Fixed viewpoints around the cell's framing camera, evenly spaced.
        const float aspect =
            static_cast<float>(options.size.width) / static_cast<float>(options.size.height);
        const marion::Camera framing = mScene.framingCamera(40.0f, aspect);
        for (int view = 0; view < options.views; ++view) {
            const float degrees =
                360.0f * static_cast<float>(view) / static_cast<float>(options.views);
            marion::Camera camera = framing;
            const glm::vec3 offset = framing.eye - framing.target;
            const float c = std::cos(glm::radians(degrees));
            const float s = std::sin(glm::radians(degrees));
            camera.eye = framing.target + glm::vec3(c * offset.x - s * offset.y,
                                                    s * offset.x + c * offset.y, offset.z);
            mCameras.push_back(camera);
        }
    }

    // The maximum-quality reference of every viewpoint.
    void renderReference(const Setting& reference) {
        mReference.clear();
        const Prepared prepared = prepare(reference);
        for (const marion::Camera& camera : mCameras) {
            mReference.push_back(render(prepared, camera, nullptr));
        }
    }

    Measurement measure(const Setting& raw) {
        const Prepared setting = prepare(raw);
        Measurement m;
        std::vector<double> times;
        for (std::size_t v = 0; v < mCameras.size(); ++v) {
            double bytes = 0.0;
            const marion::Image picture = render(setting, mCameras[v], &bytes);
            m.psnr += marion::peakSignalToNoise(mReference[v].view(), picture.view());
            m.ssim += marion::structuralSimilarity(mReference[v].view(), picture.view());
            m.bytes += bytes;
            for (int r = 0; r < mOptions.repeats; ++r) {
                const Clock::time_point start = Clock::now();
                (void)render(setting, mCameras[v], nullptr, false);
                times.push_back(
                    std::chrono::duration<double, std::milli>(Clock::now() - start).count());
            }
        }
        const double views = static_cast<double>(mCameras.size());
        m.psnr /= views;
        m.ssim /= views;
        m.bytes /= views;
        std::nth_element(times.begin(),
                         times.begin() + static_cast<std::ptrdiff_t>(times.size() / 2),
                         times.end());
        m.frameMs = times[times.size() / 2];
        return m;
    }

    [[nodiscard]] const marion::CellData& cell() const { return *mCell; }
    [[nodiscard]] const marion::CellScene& scene() const { return mScene; }

private:
    // Renders one frame, reads it back, encodes it when asked and returns it
    // decoded and scaled to the study's size (skipped when `keep` is false:
    // the timing loop measures what a server does per frame, no more).
    // A setting as the scene takes it: parameters (pixel sizes scaled with
    // the resolution) and the frame size. Made once per setting, outside
    // the timed renders.
    struct Prepared {
        marion::ParameterSet parameters;
        marion::Extent size;
        int jpegQuality = 0;
    };
    Prepared prepare(const Setting& setting) const {
        marion::ParameterSet parameters = mScene.defaults();
        for (const auto& [name, value] : setting.parameters) {
            parameters.setFromString(name, value);
        }
        marion::QualitySettings scaling;
        scaling.resolutionScale = setting.resolutionScale;
        scaling.aoSamples = parameters.integer("effects.ao_samples");
        scaling.dofSamples = parameters.integer("effects.dof_samples");
        scaling.volumeStepUm = 0.0f;
        marion::applyQuality(scaling, *mCell, parameters);
        const marion::Extent size{
            std::max(1, static_cast<int>(std::lround(static_cast<float>(mOptions.size.width) *
                                                     setting.resolutionScale))),
            std::max(1, static_cast<int>(std::lround(static_cast<float>(mOptions.size.height) *
                                                     setting.resolutionScale)))};
        return {std::move(parameters), size, setting.jpegQuality};
    }

    marion::Image render(const Prepared& setting, const marion::Camera& camera, double* bytes,
                         bool keep = true) {
        const marion::RenderTarget& frame =
            mScene.render({setting.size, camera}, setting.parameters);
        const auto ticket = mReadback.start(frame);
        const marion::ImageView pixels = mReadback.wait(ticket);
        marion::Image result;
        if (setting.jpegQuality > 0) {
            mEncoder.encode(pixels, {.quality = setting.jpegQuality}, mJpeg);
            if (bytes != nullptr) {
                *bytes = static_cast<double>(mJpeg.size());
            }
            if (keep) {
                result = upscale(marion::decodeJpeg(mJpeg).view(), mOptions.size);
            }
        } else if (keep) {
            result = upscale(pixels, mOptions.size);
        }
        mReadback.release(ticket);
        return result;
    }

    Options mOptions;
    std::shared_ptr<const marion::CellData> mCell;
    marion::ResourceManager mResources;
    marion::CellScene mScene;
    marion::PixelReadback mReadback{1};
    marion::JpegEncoder mEncoder;
    std::vector<std::uint8_t> mJpeg;
    std::vector<marion::Camera> mCameras;
    std::vector<marion::Image> mReference;
};

Options parseOptions(int argc, char** argv) {
    Options options;
    options.cell = "cell06";
    options.repeats = 5;
    marion::bench::parseStudyOptions(
        argc, argv, options,
        [&](const std::string& arg, const std::function<std::string()>& value) {
            if (arg != "--only") {
                return false;
            }
            options.only = value();
            return true;
        },
        "--out DIR [--cell builtin|cell06|MANIFEST] [--width W --height H] [--repeats N] "
        "[--views N] [--only KNOB]");
    return options;
}

int run(const Options& options) {
    marion::Context context;
    std::cerr << "quality study on " << context.device().renderer << "\n";
    const auto cell = marion::bench::loadStudyCell(options.cell);
    Study study(options, cell);

    // The layers the knobs act on, by kind.
    std::vector<std::string> fibres;
    std::vector<std::string> volumes;
    for (const marion::CellLayer& layer : cell->layers) {
        if (layer.kind == marion::LayerKind::Fibres) {
            fibres.push_back(layer.name);
        } else if (layer.kind == marion::LayerKind::Volume) {
            volumes.push_back(layer.name);
        }
    }
    // Every knob is measured against its own maximum-quality reference: the
    // base frame (every effect on at 64 samples, the default look, full
    // resolution, no JPEG) with that knob at its most accurate. Volumes are
    // shown only for the volume-step knob: the ray cast dominates a frame on
    // a software rasteriser and would hide every other knob's cost.
    const std::vector<double> steps{0.05, 0.1, 0.2, 0.4, 0.8};
    Setting base;
    base.parameters = {{"effects.ambient_occlusion", "0.6"},
                       {"effects.ao_samples", "64"},
                       {"effects.depth_of_field", "0.5"},
                       {"effects.dof_samples", "64"},
                       {"effects.fog", "0.3"}};
    Setting withVolumes = base;
    for (const std::string& v : volumes) {
        withVolumes.parameters.emplace_back(v + ".visible", "true");
        withVolumes.parameters.emplace_back(v + ".step_um", std::to_string(steps.front()));
    }
    Setting reference = base;
    std::filesystem::create_directories(options.out);
    const std::filesystem::path csvPath = options.out / "quality.csv";
    std::ofstream csv(csvPath);
    if (!csv) {
        throw marion::IoError("cannot write " + csvPath.string());
    }
    csv << "knob,value,frame_ms,psnr_db,ssim,bytes\n";
    const auto row = [&](const std::string& knob, const std::string& value, const Setting& s) {
        if (!options.only.empty() && knob != options.only) {
            return;
        }
        const Measurement m = study.measure(s);
        char line[256];
        std::snprintf(line, sizeof line, "%s,%s,%.3f,%.3f,%.5f,%.0f\n", knob.c_str(), value.c_str(),
                      m.frameMs, m.psnr, m.ssim, m.bytes);
        csv << line << std::flush;
        std::cerr << line;
    };
    const auto with = [&](std::vector<std::pair<std::string, std::string>> changes) {
        Setting s = reference;
        for (auto& change : changes) {
            for (auto& p : s.parameters) {
                if (p.first == change.first) {
                    p.second = change.second;
                    change.first.clear();
                }
            }
            if (!change.first.empty()) {
                s.parameters.push_back(change);
            }
        }
        return s;
    };

    study.renderReference(base);
    for (const float scale : {1.0f, 0.75f, 0.5f, 0.35f, 0.25f}) {
        Setting s = reference;
        s.resolutionScale = scale;
        row("resolution", std::to_string(scale).substr(0, 4), s);
    }
    if (!volumes.empty()) {
        reference = withVolumes;
        study.renderReference(reference);
        for (const double step : steps) {
            std::vector<std::pair<std::string, std::string>> changes;
            for (const std::string& v : volumes) {
                changes.emplace_back(v + ".step_um", std::to_string(step));
            }
            row("volume_step_um", std::to_string(step).substr(0, 5), with(changes));
        }
        reference = base;
        study.renderReference(reference);
    }
    for (const int samples : {64, 32, 16, 8, 4}) {
        row("ao_samples", std::to_string(samples),
            with({{"effects.ao_samples", std::to_string(samples)}}));
    }
    for (const int samples : {64, 32, 16, 8, 4}) {
        row("dof_samples", std::to_string(samples),
            with({{"effects.dof_samples", std::to_string(samples)}}));
    }
    // The blur radius is a look parameter: its reference is the default, and
    // the knob shows what a narrower blur saves and costs.
    for (const double fraction : {1.0, 0.66, 0.33, 0.0}) {
        std::vector<std::pair<std::string, std::string>> changes;
        for (const std::string& f : fibres) {
            const double radius =
                std::get<double>(study.scene().schema()->find(f + ".blur_radius")->defaultValue);
            changes.emplace_back(f + ".blur_radius", std::to_string(radius * fraction));
        }
        row("blur_fraction", std::to_string(fraction).substr(0, 4), with(changes));
    }
    // The fibre level of detail against drawing every centre-line vertex.
    if (!fibres.empty()) {
        const auto lod = [&](double px) {
            std::vector<std::pair<std::string, std::string>> changes;
            for (const std::string& f : fibres) {
                changes.emplace_back(f + ".lod_px", std::to_string(px));
            }
            return with(changes);
        };
        reference = lod(0.0);
        study.renderReference(reference);
        for (const double px : {0.0, 0.1, 0.25, 0.5, 1.0, 2.0, 4.0}) {
            row("fibre_lod_px", std::to_string(px).substr(0, 4), lod(px));
        }
        reference = base;
        study.renderReference(reference);
    }
    for (const int quality : {95, 90, 85, 80, 70, 50}) {
        Setting s = reference;
        s.jpegQuality = quality;
        row("jpeg_quality", std::to_string(quality), s);
    }
    for (const marion::QualityPreset preset :
         {marion::QualityPreset::High, marion::QualityPreset::Medium, marion::QualityPreset::Low}) {
        const marion::QualitySettings q = marion::qualitySettings(preset);
        std::vector<std::pair<std::string, std::string>> changes{
            {"effects.ao_samples", std::to_string(q.aoSamples)},
            {"effects.dof_samples", std::to_string(q.dofSamples)}};
        Setting s = with(changes);
        s.resolutionScale = q.resolutionScale;
        s.jpegQuality = q.jpegQuality;
        row("preset", marion::qualityPresetName(preset), s);
    }
    std::cerr << "wrote " << csvPath.string() << "\n";
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    try {
        return run(parseOptions(argc, argv));
    } catch (const std::exception& e) {
        std::cerr << "marion-quality-study: error: " << e.what() << "\n";
        return 2;
    }
}
