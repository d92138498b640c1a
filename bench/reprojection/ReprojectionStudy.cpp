// marion-reprojection-study: what image-space reprojection (the smart cache
// of the paper's §7) buys and costs. From each of --views viewpoints around
// the cell's framing camera it renders the frame with its depth (as a cache
// would keep it), re-projects it to cameras offset by an orbit about the up
// axis through the target (0.5 to 10 degrees) and by a dolly (the distance
// x 0.9 to 1.1), renders those cameras exactly, and compares (PSNR, SSIM),
// beside the frame not warped at all, with both warp methods (mesh and
// compute splat). The source colour is the frame's JPEG (quality 85, what
// the cache holds) or its raw pixels; the mesh's grid step, pixel points
// and tear threshold vary at 2 degrees. Times are medians of
// --repeats: the warp (upload, warp, fill, read-back) against the render
// (render, read-back) of the same frame. One CSV row per measurement:
//   cell,view,motion,offset,variant,colour,grid_step,tear,points,psnr_db,
//   ssim,still_psnr_db,still_ssim,holes,invented,warp_ms,render_ms
// (variants "mesh" and "splat": the two WarpMethods with the defaults, at
// every offset; grid_step, points, tear: the mesh's option varied at 2
// degrees).
// bench/reprojection/plot_reprojection.py draws the front.
//
//   marion-reprojection-study --out FILE.csv [--cell builtin|cell06|MANIFEST]
//                             [--width 1280 --height 720] [--repeats 3] [--views 3]
//                             [--dump DIR]   (PNGs of the 2-degree orbit)

#include "../support/StudyCamera.h"
#include "../support/StudyCell.h"
#include "../support/StudyOptions.h"

#include <marion/codec/ImageCodec.h>
#include <marion/composite/Reprojection.h>
#include <marion/core/Error.h>
#include <marion/core/Image.h>
#include <marion/gl/Context.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scenes/CellScene.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;

struct Options : marion::bench::StudyOptions {
    std::filesystem::path dump; // PNGs of the 2-degree orbit: source, exact, warp
};

using marion::bench::dolly;
using marion::bench::orbit;

double medianMs(int repeats, const std::function<void()>& work) {
    std::vector<double> times;
    for (int r = 0; r < repeats; ++r) {
        const Clock::time_point start = Clock::now();
        work();
        times.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
    }
    std::nth_element(times.begin(), times.begin() + static_cast<std::ptrdiff_t>(times.size() / 2),
                     times.end());
    return times[times.size() / 2];
}

class Study {
public:
    Study(const Options& options, std::shared_ptr<const marion::CellData> cell)
        : mOptions(options)
        , mCell(std::move(cell))
        , mResources(marion::ShaderLibrary(marion::ShaderLibrary::defaultRoot()))
        , mScene(mResources, mCell)
        , mReprojector(mResources) {}

    void run(std::ostream& csv) {
        const float aspect =
            static_cast<float>(mOptions.size.width) / static_cast<float>(mOptions.size.height);
        const marion::Camera framing = mScene.framingCamera(40.0f, aspect);
        for (int view = 0; view < mOptions.views; ++view) {
            const marion::Camera from = orbit(framing, 360.0f * static_cast<float>(view) /
                                                           static_cast<float>(mOptions.views));
            // The source frame, as a cache keeps it: colour and depth codes.
            const marion::RenderTarget& target =
                mScene.render({mOptions.size, from, std::nullopt, true}, mScene.defaults());
            const marion::Image raw = marion::readColour(target);
            const std::vector<std::uint16_t> codes =
                mReprojector.encodeDepth(target.colour(1), mOptions.size, from);
            std::vector<std::uint8_t> jpeg;
            mEncoder.encode(raw.view(), {.quality = 85}, jpeg);
            const marion::Image decoded = marion::decodeJpeg(jpeg);

            struct Offset {
                const char* motion;
                float amount;
                marion::Camera camera;
            };
            std::vector<Offset> offsets;
            for (const float degrees : {0.0f, 0.25f, 0.5f, 1.0f, 2.0f, 3.0f, 5.0f, 10.0f}) {
                offsets.push_back({"orbit", degrees, orbit(from, degrees)});
            }
            for (const float factor : {0.9f, 0.95f, 0.98f, 1.02f, 1.05f, 1.1f}) {
                offsets.push_back({"dolly", factor, dolly(from, factor)});
            }
            for (const Offset& offset : offsets) {
                const marion::Image exact = render(offset.camera);
                const double renderMs =
                    medianMs(mOptions.repeats, [&] { (void)render(offset.camera); });
                const double stillPsnr = marion::peakSignalToNoise(exact.view(), decoded.view());
                const double stillSsim = marion::structuralSimilarity(exact.view(), decoded.view());
                const auto measure = [&](const char* variant, const char* colourName,
                                         const marion::Image& colour,
                                         const marion::ReprojectionOptions& warpOptions) {
                    const marion::ReprojectionSource source{colour.view(), codes, mOptions.size,
                                                            from};
                    marion::Reprojected warped;
                    marion::Image picture;
                    const double warpMs = medianMs(mOptions.repeats, [&] {
                        warped = mReprojector.reproject(source, offset.camera, mOptions.size,
                                                        warpOptions);
                        picture = marion::readColour(*warped.target);
                    });
                    char row[512];
                    std::snprintf(
                        row, sizeof row,
                        "%s,%d,%s,%g,%s,%s,%d,%g,%d,%.3f,%.5f,%.3f,%.5f,%.5f,%.5f,%.2f,%.2f\n",
                        mOptions.cell.c_str(), view, offset.motion, double(offset.amount), variant,
                        colourName, warpOptions.gridStepPx, double(warpOptions.tear),
                        warpOptions.pixelPoints ? 1 : 0,
                        marion::peakSignalToNoise(exact.view(), picture.view()),
                        marion::structuralSimilarity(exact.view(), picture.view()), stillPsnr,
                        stillSsim, warped.holeFraction, warped.inventedFraction, warpMs, renderMs);
                    csv << row << std::flush;
                    if (!mOptions.dump.empty() && std::string(offset.motion) == "orbit" &&
                        offset.amount == 2.0f && std::string(variant) == "splat") {
                        const std::string stem = mOptions.dump.string() + "/" + mOptions.cell +
                                                 "-view" + std::to_string(view) + "-" + colourName;
                        marion::writeImageFile(stem + "-warp.png", picture.view());
                        marion::writeImageFile(stem + "-exact.png", exact.view());
                        marion::writeImageFile(stem + "-source.png", colour.view());
                    }
                    std::cerr << row;
                };
                marion::ReprojectionOptions mesh;
                mesh.method = marion::WarpMethod::Mesh;
                marion::ReprojectionOptions splat;
                splat.method = marion::WarpMethod::Splat;
                measure("mesh", "jpeg", decoded, mesh);
                measure("mesh", "raw", raw, mesh);
                measure("splat", "jpeg", decoded, splat);
                measure("splat", "raw", raw, splat);
                if (std::string(offset.motion) == "orbit" && offset.amount == 2.0f) {
                    for (const int step : {1, 2, 4, 8}) {
                        marion::ReprojectionOptions o = mesh;
                        o.gridStepPx = step;
                        measure("grid_step", "jpeg", decoded, o);
                        o.pixelPoints = false;
                        measure("points", "jpeg", decoded, o);
                    }
                    for (const float tear : {0.02f, 0.05f, 0.1f, 0.5f}) {
                        marion::ReprojectionOptions o = mesh;
                        o.tear = tear;
                        measure("tear", "jpeg", decoded, o);
                    }
                }
            }
        }
    }

private:
    marion::Image render(const marion::Camera& camera) {
        const marion::RenderTarget& frame =
            mScene.render({mOptions.size, camera}, mScene.defaults());
        const auto ticket = mReadback.start(frame);
        marion::Image image = marion::Image::copyOf(mReadback.wait(ticket));
        mReadback.release(ticket);
        return image;
    }

    Options mOptions;
    std::shared_ptr<const marion::CellData> mCell;
    marion::ResourceManager mResources;
    marion::CellScene mScene;
    marion::FrameReprojector mReprojector;
    marion::PixelReadback mReadback{1};
    marion::JpegEncoder mEncoder;
};

Options parseOptions(int argc, char** argv) {
    Options options;
    options.cell = "builtin";
    marion::bench::parseStudyOptions(
        argc, argv, options,
        [&](const std::string& arg, const std::function<std::string()>& value) {
            if (arg != "--dump") {
                return false;
            }
            options.dump = value();
            return true;
        },
        "--out FILE.csv [--cell builtin|cell06|MANIFEST] [--width W --height H] [--repeats N] "
        "[--views N] [--dump DIR]");
    return options;
}

} // namespace

int main(int argc, char** argv) {
    try {
        const Options options = parseOptions(argc, argv);
        marion::Context context;
        std::cerr << "reprojection study on " << context.device().renderer << "\n";
        Study study(options, marion::bench::loadStudyCell(options.cell));
        std::ofstream csv(options.out);
        csv << "cell,view,motion,offset,variant,colour,grid_step,tear,points,psnr_db,ssim,"
               "still_psnr_db,still_ssim,holes,invented,warp_ms,render_ms\n";
        study.run(csv);
        return 0;
    } catch (const std::exception& e) {
        std::cerr << "marion-reprojection-study: error: " << e.what() << "\n";
        return 2;
    }
}
