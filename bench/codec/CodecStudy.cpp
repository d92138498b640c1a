// marion-codec-study: what H.264 buys over JPEG for the frames a client
// drags through, and what it costs. It renders a drag as the web client asks
// for it (--frames frames at the --drag-preset quality preset, the camera
// orbiting --step degrees a frame about the up axis from the framing
// camera, as a finger moves it at 60 Hz), then the resting frame at the
// high preset, and codes them as JPEG at qualities 40..95 and as one H.264
// stream (an IDR, then predicted frames) at rate factors 6..33 for each
// libx264 preset asked for, decoding each to compare with the raw render
// (PSNR, SSIM). One CSV row per codec setting and kind of frame:
//   cell,width,height,codec,preset,setting,kind,frames,bytes,encode_ms,psnr_db,ssim
// kind: "jpeg" (the drag's frames), "rest_jpeg" (the resting frame); for
// H.264 "idr" (the stream's first frame), "p" (the drag's others, means),
// "rest_p" (the resting frame predicted from the drag's last) and
// "rest_idr" (the resting frame as an IDR). bench/codec/plot_codec.py draws
// bytes against PSNR and reads off bytes at equal PSNR.
//
//   marion-codec-study --out FILE.csv [--cell builtin|cell06|MANIFEST]
//                      [--width 1280 --height 720] [--frames 24] [--step 0.5]
//                      [--drag-preset low|medium|high|none]
//                      [--presets ultrafast,superfast,veryfast,faster]

#include "../support/StudyCamera.h"
#include "../support/StudyCell.h"
#include "../support/StudyOptions.h"

#include <marion/codec/ImageCodec.h>
#include <marion/codec/VideoCodec.h>
#include <marion/core/Error.h>
#include <marion/core/Image.h>
#include <marion/gl/Context.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scene/FrameRenderer.h>
#include <marion/scene/QualityPreset.h>
#include <marion/scenes/CellScene.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;

struct Options : marion::bench::StudyOptions {
    int frames = 24;
    float step = 0.5f;
    std::optional<marion::QualityPreset> dragPreset = marion::QualityPreset::Low;
    std::vector<std::string> presets{"ultrafast", "superfast", "veryfast", "faster"};
};

using marion::bench::orbit;

double msSince(Clock::time_point start) {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// Means over frames of one setting.
struct Tally {
    int frames = 0;
    double bytes = 0.0;
    double encodeMs = 0.0;
    double psnr = 0.0;
    double ssim = 0.0;

    void add(std::size_t b, double ms, const marion::Image& raw, const marion::ImageView& coded) {
        ++frames;
        bytes += static_cast<double>(b);
        encodeMs += ms;
        psnr += marion::peakSignalToNoise(raw.view(), coded);
        ssim += marion::structuralSimilarity(raw.view(), coded);
    }
};

class Study {
public:
    Study(const Options& options, std::shared_ptr<const marion::CellData> cell)
        : mOptions(options)
        , mCell(std::move(cell))
        , mResources(marion::ShaderLibrary(marion::ShaderLibrary::defaultRoot()))
        , mScene(mResources, mCell)
        , mFrames(mScene, *mCell) {}

    void run(std::ostream& csv) {
        const marion::Camera framing = mFrames.framingCamera(mOptions.size);
        std::vector<marion::Image> frames;
        marion::Camera last = framing;
        for (int i = 0; i < mOptions.frames; ++i) {
            last = orbit(framing, mOptions.step * static_cast<float>(i));
            frames.push_back(render(last, mOptions.dragPreset));
        }
        const marion::Image rest = render(last, marion::QualityPreset::High);
        std::cerr << "rendered " << frames.size() << " frames at " << mOptions.size.width << "x"
                  << mOptions.size.height << " and the resting one\n";

        marion::JpegEncoder jpeg;
        for (const int quality : {40, 50, 60, 70, 75, 80, 85, 90, 95}) {
            Tally tally;
            std::vector<std::uint8_t> bytes;
            for (const marion::Image& raw : frames) {
                const Clock::time_point start = Clock::now();
                jpeg.encode(raw.view(), {.quality = quality}, bytes);
                const double ms = msSince(start);
                const marion::Image decoded = marion::decodeJpeg(bytes);
                tally.add(bytes.size(), ms, raw, decoded.view());
            }
            write(csv, "jpeg", "-", quality, "jpeg", tally);
            Tally resting;
            const Clock::time_point start = Clock::now();
            jpeg.encode(rest.view(), {.quality = quality}, bytes);
            const double ms = msSince(start);
            resting.add(bytes.size(), ms, rest, marion::decodeJpeg(bytes).view());
            write(csv, "jpeg", "-", quality, "rest_jpeg", resting);
        }
        for (const std::string& preset : mOptions.presets) {
            for (const int crf : {6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30, 33}) {
                marion::H264Encoder encoder(
                    {.encoder = "libx264", .preset = preset, .rateFactor = crf});
                marion::H264Decoder decoder;
                Tally idr;
                Tally predicted;
                marion::AccessUnit unit;
                // Codes `raw` into the stream and tallies its decoded picture
                // (the top-left raw size of it) in `keyed` or `other`.
                const auto code = [&](const marion::Image& raw, bool key, Tally& keyed,
                                      Tally& other) {
                    const Clock::time_point start = Clock::now();
                    encoder.encode(raw.view(), 85, key, unit);
                    const double ms = msSince(start);
                    const marion::Image decoded = decoder.decode(unit.bytes);
                    marion::ImageView picture = decoded.view();
                    picture.width = raw.width();
                    picture.height = raw.height();
                    (unit.keyframe ? keyed : other).add(unit.bytes.size(), ms, raw, picture);
                };
                for (const marion::Image& raw : frames) {
                    code(raw, false, idr, predicted);
                }
                write(csv, "h264", preset, crf, "idr", idr);
                write(csv, "h264", preset, crf, "p", predicted);
                // The resting frame: predicted from the drag's last, or an IDR.
                for (const bool key : {false, true}) {
                    Tally resting;
                    code(rest, key, resting, resting);
                    write(csv, "h264", preset, crf, key ? "rest_idr" : "rest_p", resting);
                }
            }
        }
    }

private:
    marion::Image render(const marion::Camera& camera,
                         std::optional<marion::QualityPreset> preset) {
        const marion::RenderedFrame frame =
            mFrames.render({mOptions.size, camera, preset}, mScene.defaults());
        const auto ticket = mReadback.start(*frame.target);
        marion::Image image = marion::Image::copyOf(mReadback.wait(ticket));
        mReadback.release(ticket);
        return image;
    }

    void write(std::ostream& csv, const char* codec, const std::string& preset, int setting,
               const char* kind, const Tally& tally) const {
        if (tally.frames == 0) {
            return;
        }
        const double n = tally.frames;
        char row[256];
        std::snprintf(row, sizeof row, "%s,%d,%d,%s,%s,%d,%s,%d,%.0f,%.3f,%.3f,%.5f\n",
                      mOptions.cell.c_str(), mOptions.size.width, mOptions.size.height, codec,
                      preset.c_str(), setting, kind, tally.frames, tally.bytes / n,
                      tally.encodeMs / n, tally.psnr / n, tally.ssim / n);
        csv << row << std::flush;
        std::cerr << row;
    }

    Options mOptions;
    std::shared_ptr<const marion::CellData> mCell;
    marion::ResourceManager mResources;
    marion::CellScene mScene;
    marion::FrameRenderer mFrames;
    marion::PixelReadback mReadback{1};
};

Options parseOptions(int argc, char** argv) {
    Options options;
    options.cell = "builtin";
    marion::bench::parseStudyOptions(
        argc, argv, options,
        [&](const std::string& arg, const std::function<std::string()>& value) {
            if (arg == "--frames") {
                options.frames = std::stoi(value());
            } else if (arg == "--step") {
                options.step = std::stof(value());
            } else if (arg == "--drag-preset") {
                const std::string name = value();
                options.dragPreset =
                    name == "none" ? std::nullopt : std::optional(marion::parseQualityPreset(name));
            } else if (arg == "--presets") {
                options.presets.clear();
                std::stringstream list(value());
                for (std::string name; std::getline(list, name, ',');) {
                    options.presets.push_back(name);
                }
            } else {
                return false;
            }
            return true;
        },
        "--out FILE.csv [--cell builtin|cell06|MANIFEST] [--width W --height H] [--frames N] "
        "[--step DEG] [--drag-preset low|medium|high|none] [--presets a,b,...]");
    if (options.frames < 2 || options.frames > 600) {
        throw marion::ConfigError("--frames must be 2..600");
    }
    return options;
}

} // namespace

int main(int argc, char** argv) {
    try {
        const Options options = parseOptions(argc, argv);
        marion::Context context;
        std::cerr << "codec study on " << context.device().renderer << "\n";
        Study study(options, marion::bench::loadStudyCell(options.cell));
        std::ofstream csv(options.out);
        csv << "cell,width,height,codec,preset,setting,kind,frames,bytes,encode_ms,psnr_db,ssim\n";
        study.run(csv);
        return 0;
    } catch (const std::exception& e) {
        std::cerr << "marion-codec-study: error: " << e.what() << "\n";
        return 2;
    }
}
