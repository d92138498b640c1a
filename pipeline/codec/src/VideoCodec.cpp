#include "YuvConversion.h"

#include <marion/codec/VideoCodec.h>
#include <marion/core/Error.h>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavutil/error.h>
#include <libavutil/imgutils.h>
#include <libavutil/log.h>
#include <libavutil/opt.h>
}

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <string_view>
#include <utility>

namespace marion {
namespace {

// libavcodec's keyint for "never on its own": keyframes come only when asked
// for (x264's X264_KEYINT_MAX_INFINITE).
constexpr int KEYINT_INFINITE = 1 << 30;
constexpr int MAX_SIDE = 8192;

// libavcodec's log, through spdlog: warnings and errors only (libx264 says
// its statistics at info level when an encoder closes), and nothing on a
// thread that expects failures (probing h264_nvenc, decoding in tests),
// whose errors come back as exceptions.
thread_local bool tQuiet = false;

void routeLogs() {
    static std::once_flag once;
    std::call_once(once, [] {
        av_log_set_callback([](void* object, int level, const char* format, va_list args) {
            if (level > AV_LOG_WARNING || tQuiet) {
                return;
            }
            std::array<char, 1024> line{};
            int prefix = 1;
            av_log_format_line(object, level, format, args, line.data(),
                               static_cast<int>(line.size()), &prefix);
            std::string text = line.data();
            while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) {
                text.pop_back();
            }
            if (level <= AV_LOG_ERROR) {
                spdlog::error("libavcodec: {}", text);
            } else {
                spdlog::warn("libavcodec: {}", text);
            }
        });
    });
}

// Silences libavcodec's log on this thread while it lives.
struct QuietLog {
    bool was = tQuiet;
    QuietLog() { tQuiet = true; }
    ~QuietLog() { tQuiet = was; }
    QuietLog(const QuietLog&) = delete;
    QuietLog& operator=(const QuietLog&) = delete;
};

std::string averror(int code) {
    std::array<char, AV_ERROR_MAX_STRING_SIZE> text{};
    av_strerror(code, text.data(), text.size());
    return text.data();
}

AVPixelFormat avFormat(PixelFormat format) {
    switch (format) {
    case PixelFormat::RGBA8:
        return AV_PIX_FMT_RGBA;
    case PixelFormat::RGB8:
        return AV_PIX_FMT_RGB24;
    case PixelFormat::Gray8:
        break;
    }
    return AV_PIX_FMT_NONE;
}

struct CodecContextFree {
    void operator()(AVCodecContext* c) const noexcept { avcodec_free_context(&c); }
};
struct FrameFree {
    void operator()(AVFrame* f) const noexcept { av_frame_free(&f); }
};
struct PacketFree {
    void operator()(AVPacket* p) const noexcept { av_packet_free(&p); }
};
using CodecContextPtr = std::unique_ptr<AVCodecContext, CodecContextFree>;
using FramePtr = std::unique_ptr<AVFrame, FrameFree>;
using PacketPtr = std::unique_ptr<AVPacket, PacketFree>;

// nvenc has no constant-rate factor; its constant QP that lands near
// libx264's CRF on the cell is the same number (both are H.264 QP scales).
void setQuality(AVCodecContext& context, std::string_view name, int quality, int rateFactor) {
    const int crf = rateFactor > 0 ? rateFactor : h264RateFactor(quality);
    if (name == "libx264") {
        av_opt_set_double(context.priv_data, "crf", crf, 0);
    } else {
        av_opt_set_int(context.priv_data, "qp", crf, 0);
    }
}

// A context for `name` at width x height, opened, or null with why in
// `error`.
CodecContextPtr openEncoder(std::string_view name, const H264Options& options, int width,
                            int height, int quality, std::string& error) {
    const AVCodec* codec = avcodec_find_encoder_by_name(std::string(name).c_str());
    if (codec == nullptr) {
        error = "libavcodec has no " + std::string(name);
        return nullptr;
    }
    CodecContextPtr context(avcodec_alloc_context3(codec));
    if (!context) {
        error = "out of memory";
        return nullptr;
    }
    context->width = width;
    context->height = height;
    context->pix_fmt = AV_PIX_FMT_YUV420P;
    context->time_base = {1, 1000};
    context->framerate = {0, 1};
    context->gop_size = KEYINT_INFINITE;
    context->max_b_frames = 0;
    // sRGB pixels, BT.709 matrix in limited range: what the VUI tells the
    // decoder, and what the conversion below writes.
    context->colorspace = AVCOL_SPC_BT709;
    context->color_range = AVCOL_RANGE_MPEG;
    context->color_primaries = AVCOL_PRI_BT709;
    context->color_trc = AVCOL_TRC_IEC61966_2_1;
    context->thread_count = options.threads;
    context->thread_type = FF_THREAD_SLICE;
    if (name == "libx264") {
        av_opt_set(context->priv_data, "preset", options.preset.c_str(), 0);
        av_opt_set(context->priv_data, "tune", "zerolatency", 0);
        av_opt_set(context->priv_data, "profile", "high", 0);
        av_opt_set_int(context->priv_data, "forced-idr", 1, 0);
        // Keyframes only when asked for: a scene cut would add one of its own.
        av_opt_set(context->priv_data, "x264-params", "scenecut=0:repeat-headers=1", 0);
    } else {
        av_opt_set(context->priv_data, "preset", "p2", 0);
        av_opt_set(context->priv_data, "tune", "ull", 0);
        av_opt_set(context->priv_data, "rc", "constqp", 0);
        av_opt_set_int(context->priv_data, "zerolatency", 1, 0);
        av_opt_set_int(context->priv_data, "delay", 0, 0);
        av_opt_set_int(context->priv_data, "forced-idr", 1, 0);
        av_opt_set(context->priv_data, "profile", "high", 0);
    }
    setQuality(*context, name, quality, options.rateFactor);
    int opened = 0;
    {
        // Quiet: a missing NVIDIA driver is an expected answer, said below.
        const QuietLog quiet;
        opened = avcodec_open2(context.get(), codec, nullptr);
    }
    if (opened < 0) {
        error = name == "h264_nvenc" ? "no NVIDIA encoder here (" + averror(opened) + ")"
                                     : averror(opened);
        return nullptr;
    }
    return context;
}

std::vector<std::string> probeEncoders() {
    routeLogs();
    std::vector<std::string> found;
    for (const std::string_view name : {"h264_nvenc", "libx264"}) {
        std::string why;
        if (openEncoder(name, {}, 256, 144, 85, why)) {
            found.emplace_back(name);
        } else {
            spdlog::info("H.264: {} is not available: {}", name, why);
        }
    }
    return found;
}

// The SPS's profile, constraint flags and level: "avc1.PPCCLL".
std::string codecStringOf(const std::vector<std::uint8_t>& unit) {
    for (std::size_t i = 0; i + 7 < unit.size(); ++i) {
        if (unit[i] == 0 && unit[i + 1] == 0 && unit[i + 2] == 1 && (unit[i + 3] & 0x1F) == 7) {
            std::array<char, 16> text{};
            std::snprintf(text.data(), text.size(), "avc1.%02x%02x%02x", unit[i + 4], unit[i + 5],
                          unit[i + 6]);
            return text.data();
        }
    }
    return {};
}

} // namespace

int h264RateFactor(int quality) noexcept {
    // Fitted in bench/codec on the built-in cell at 1280x720 (bench/README.md,
    // "H.264 beside JPEG"): the rate factor whose predicted frames of a drag
    // at the low preset, and whose resting frame at the high one, match the
    // JPEG's PSNR at `quality` within about 0.5 dB (q40: 20, q75: 13, q85:
    // 11, q95: 9).
    const int q = std::clamp(quality, 1, 100);
    return std::clamp(static_cast<int>(std::lround(29.0 - 0.21 * q)), 8, 40);
}

struct H264Encoder::Impl {
    H264Options options;
    CodecContextPtr context;
    FramePtr frame;
    PacketPtr packet;
    AVPixelFormat sourceFormat = AV_PIX_FMT_NONE;
    std::string name;
    std::string codecString;
    int width = 0; // the image's size; the coded one is even
    int height = 0;
    int quality = 0;
    std::int64_t pts = 0;

    void close() {
        context.reset();
        frame.reset();
    }

    void open(const ImageView& image, int wantedQuality) {
        close();
        const int codedWidth = (image.width + 1) & ~1;
        const int codedHeight = (image.height + 1) & ~1;
        std::vector<std::string> candidates;
        if (options.encoder == "auto") {
            candidates = H264Encoder::available();
        } else {
            candidates = {options.encoder};
        }
        std::string why;
        for (const std::string& candidate : candidates) {
            std::string error;
            context =
                openEncoder(candidate, options, codedWidth, codedHeight, wantedQuality, error);
            if (context) {
                name = candidate;
                break;
            }
            why += (why.empty() ? "" : "; ") + candidate + ": " + error;
        }
        if (!context) {
            throw ImageError("no H.264 encoder opened at " + std::to_string(codedWidth) + "x" +
                             std::to_string(codedHeight) +
                             (why.empty() ? std::string(" (none is available)") : ": " + why));
        }
        frame.reset(av_frame_alloc());
        packet.reset(av_packet_alloc());
        if (!frame || !packet) {
            throw ImageError("out of memory for an H.264 frame");
        }
        frame->format = AV_PIX_FMT_YUV420P;
        frame->width = codedWidth;
        frame->height = codedHeight;
        if (const int got = av_frame_get_buffer(frame.get(), 0); got < 0) {
            throw ImageError("cannot allocate an H.264 frame: " + averror(got));
        }
        sourceFormat = avFormat(image.format);
        width = image.width;
        height = image.height;
        quality = wantedQuality;
        codecString.clear();
    }

    // The image into the frame's planes, its last column and row repeated
    // into the padding.
    void convert(const ImageView& image) {
        if (av_frame_make_writable(frame.get()) < 0) {
            throw ImageError("the H.264 frame cannot be written");
        }
        yuv::fromRgb(image,
                     {frame->data[0], frame->data[1], frame->data[2], frame->linesize[0],
                      frame->linesize[1], frame->linesize[2]},
                     frame->width, frame->height);
    }

    void encode(const ImageView& image, int wantedQuality, bool keyframe, AccessUnit& out) {
        if (!context || image.width != width || image.height != height ||
            avFormat(image.format) != sourceFormat ||
            (wantedQuality != quality && name != "libx264")) {
            open(image, wantedQuality);
            keyframe = true;
        } else if (wantedQuality != quality) {
            // libx264 reconfigures its rate factor between frames.
            setQuality(*context, name, wantedQuality, options.rateFactor);
            quality = wantedQuality;
        }
        convert(image);
        frame->pts = pts++;
        frame->pict_type = keyframe ? AV_PICTURE_TYPE_I : AV_PICTURE_TYPE_NONE;
        if (const int sent = avcodec_send_frame(context.get(), frame.get()); sent < 0) {
            throw ImageError("H.264 encoding failed (" + name + "): " + averror(sent));
        }
        out.bytes.clear();
        out.keyframe = false;
        for (;;) {
            const int got = avcodec_receive_packet(context.get(), packet.get());
            if (got == AVERROR(EAGAIN) || got == AVERROR_EOF) {
                break;
            }
            if (got < 0) {
                throw ImageError("H.264 encoding failed (" + name + "): " + averror(got));
            }
            out.bytes.insert(out.bytes.end(), packet->data, packet->data + packet->size);
            out.keyframe = out.keyframe || (packet->flags & AV_PKT_FLAG_KEY) != 0;
            av_packet_unref(packet.get());
        }
        if (out.bytes.empty()) {
            throw ImageError("the H.264 encoder (" + name +
                             ") held the frame back: it must emit each frame at once");
        }
        if (keyframe && !out.keyframe) {
            throw ImageError("the H.264 encoder (" + name + ") did not make the IDR asked for");
        }
        if (out.keyframe && codecString.empty()) {
            codecString = codecStringOf(out.bytes);
        }
    }
};

H264Encoder::H264Encoder(H264Options options)
    : mImpl(std::make_unique<Impl>()) {
    routeLogs();
    if (options.encoder != "auto" && options.encoder != "libx264" &&
        options.encoder != "h264_nvenc") {
        throw ImageError("unknown H.264 encoder \"" + options.encoder +
                         "\" (known: auto, libx264, h264_nvenc)");
    }
    if (options.rateFactor < 0 || options.rateFactor > 51) {
        throw ImageError("the H.264 rate factor must be 0 (from the quality) or 1..51, not " +
                         std::to_string(options.rateFactor));
    }
    if (options.threads < 1 || options.threads > 64) {
        throw ImageError("H.264 encoder threads must be 1..64, not " +
                         std::to_string(options.threads));
    }
    if (options.encoder != "auto" &&
        avcodec_find_encoder_by_name(options.encoder.c_str()) == nullptr) {
        throw ImageError("this libavcodec has no " + options.encoder + " encoder");
    }
    mImpl->options = std::move(options);
}

H264Encoder::~H264Encoder() = default;
H264Encoder::H264Encoder(H264Encoder&&) noexcept = default;
H264Encoder& H264Encoder::operator=(H264Encoder&&) noexcept = default;

void H264Encoder::encode(const ImageView& image, int quality, bool keyframe, AccessUnit& out) {
    if (image.empty()) {
        throw ImageError("cannot encode an empty image as H.264");
    }
    if (image.width > MAX_SIDE || image.height > MAX_SIDE) {
        throw ImageError("cannot encode " + std::to_string(image.width) + "x" +
                         std::to_string(image.height) + " as H.264: at most " +
                         std::to_string(MAX_SIDE) + " pixels a side");
    }
    if (avFormat(image.format) == AV_PIX_FMT_NONE) {
        throw ImageError("H.264 encodes RGBA8 or RGB8 images, not grey ones");
    }
    if (image.stride < std::ptrdiff_t{image.width} * bytesPerPixel(image.format)) {
        throw ImageError("cannot encode an image whose stride is shorter than its rows");
    }
    try {
        mImpl->encode(image, quality, keyframe, out);
    } catch (...) {
        mImpl->close(); // the next frame starts a new stream with an IDR
        throw;
    }
}

std::string H264Encoder::name() const {
    return mImpl->context ? mImpl->name : std::string();
}

std::string H264Encoder::codecString() const {
    return mImpl->codecString;
}

std::vector<std::string> H264Encoder::available() {
    static const std::vector<std::string> found = probeEncoders();
    return found;
}

struct H264Decoder::Impl {
    CodecContextPtr context;
    FramePtr frame;
    PacketPtr packet;
};

H264Decoder::H264Decoder()
    : mImpl(std::make_unique<Impl>()) {
    routeLogs();
    const AVCodec* codec = avcodec_find_decoder(AV_CODEC_ID_H264);
    if (codec == nullptr) {
        throw ImageError("this libavcodec has no H.264 decoder");
    }
    mImpl->context.reset(avcodec_alloc_context3(codec));
    mImpl->frame.reset(av_frame_alloc());
    mImpl->packet.reset(av_packet_alloc());
    if (!mImpl->context || !mImpl->frame || !mImpl->packet) {
        throw ImageError("out of memory for an H.264 decoder");
    }
    mImpl->context->thread_count = 1;
    mImpl->context->flags |= AV_CODEC_FLAG_LOW_DELAY;
    if (const int opened = avcodec_open2(mImpl->context.get(), codec, nullptr); opened < 0) {
        throw ImageError("cannot open the H.264 decoder: " + averror(opened));
    }
}

H264Decoder::~H264Decoder() = default;

Image H264Decoder::decode(std::span<const std::uint8_t> unit) {
    Impl& d = *mImpl;
    const QuietLog quiet; // a unit that does not decode is an exception
    if (av_new_packet(d.packet.get(), static_cast<int>(unit.size())) < 0) {
        throw ImageError("out of memory for an H.264 packet");
    }
    std::memcpy(d.packet->data, unit.data(), unit.size());
    const int sent = avcodec_send_packet(d.context.get(), d.packet.get());
    av_packet_unref(d.packet.get());
    if (sent < 0) {
        throw ImageError("the H.264 unit does not decode: " + averror(sent));
    }
    const int got = avcodec_receive_frame(d.context.get(), d.frame.get());
    if (got < 0) {
        throw ImageError("the H.264 unit gave no picture: " + averror(got));
    }
    if (d.frame->decode_error_flags != 0 || (d.frame->flags & AV_FRAME_FLAG_CORRUPT) != 0) {
        av_frame_unref(d.frame.get());
        throw ImageError("the H.264 unit decoded with errors (a missing reference?)");
    }
    const int width = d.frame->width;
    const int height = d.frame->height;
    const auto format = static_cast<AVPixelFormat>(d.frame->format);
    if (format != AV_PIX_FMT_YUV420P && format != AV_PIX_FMT_YUVJ420P) {
        av_frame_unref(d.frame.get());
        throw ImageError("the H.264 picture is not 8-bit 4:2:0 (this decoder's only format)");
    }
    const yuv::Matrix matrix =
        d.frame->colorspace == AVCOL_SPC_BT709 ? yuv::Matrix::Bt709 : yuv::Matrix::Bt601;
    const bool fullRange =
        d.frame->color_range == AVCOL_RANGE_JPEG || format == AV_PIX_FMT_YUVJ420P;
    Image picture(width, height, PixelFormat::RGBA8);
    yuv::toRgba({d.frame->data[0], d.frame->data[1], d.frame->data[2], d.frame->linesize[0],
                 d.frame->linesize[1], d.frame->linesize[2]},
                width, height, matrix, fullRange, picture);
    av_frame_unref(d.frame.get());
    return picture;
}

} // namespace marion
