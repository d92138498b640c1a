#pragma once
// H.264 through libavcodec (paper §5.4.3's image stream, beyond JPEG): an
// encoder per connection whose frames after the first are predicted from
// the one before, so a client dragging the camera receives a fraction of a
// JPEG's bytes at the same quality. Each encode() is one Annex-B access unit
// (start codes; SPS and PPS before every IDR), emitted at once: no B-frames,
// no look-ahead, no frame held back. The encoder is chosen at run time: an
// NVIDIA encoder (h264_nvenc) when one opens on this machine, libx264
// otherwise; nothing is assumed from the build.

#include <marion/core/Export.h>
#include <marion/core/Image.h>

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace marion {

struct H264Options {
    // "auto" (h264_nvenc when it opens, else libx264), "libx264" or
    // "h264_nvenc".
    std::string encoder = "auto";
    // libx264's speed preset (bench/README.md, "H.264 beside JPEG").
    std::string preset = "veryfast";
    int threads = 1; // libx264's threads per frame (sliced, no delay)
    // The rate factor (libx264's CRF, h264_nvenc's constant QP) instead of
    // h264RateFactor(quality); 0: from the quality (the studies sweep it).
    int rateFactor = 0;
};

// The libx264 constant-rate factor that matches JPEG quality `quality`
// (1..100) in PSNR on the cell (bench/codec's study): the request's quality
// means the same picture whatever the codec.
[[nodiscard]] MARION_EXPORT int h264RateFactor(int quality) noexcept;

struct AccessUnit {
    std::vector<std::uint8_t> bytes; // Annex-B NAL units of one frame
    bool keyframe = false;           // an IDR: decodable on its own
};

class MARION_EXPORT H264Encoder {
public:
    // Opens nothing yet: the stream starts at the first encode(). Throws
    // ImageError when `options.encoder` is not one of the names above or
    // libavcodec has no such encoder.
    explicit H264Encoder(H264Options options = {});
    ~H264Encoder();
    H264Encoder(const H264Encoder&) = delete;
    H264Encoder& operator=(const H264Encoder&) = delete;
    H264Encoder(H264Encoder&&) noexcept;
    H264Encoder& operator=(H264Encoder&&) noexcept;

    // Encodes `image` (RGBA8 or RGB8, either row order) at JPEG-equivalent
    // `quality` into `out`. An IDR when `keyframe`, on the first frame and
    // whenever the size changes (the stream restarts at the new size). 4:2:0
    // is coded in 2x2 blocks: an odd width or height is padded by a copy of
    // its last column or row, which the decoded picture keeps (a client
    // draws the image's own size of it). Throws ImageError when the image is
    // empty, too large, or the encoder fails; the next frame is then an IDR.
    void encode(const ImageView& image, int quality, bool keyframe, AccessUnit& out);

    // The libavcodec encoder in use ("libx264", "h264_nvenc"); empty before
    // the first frame.
    [[nodiscard]] std::string name() const;
    // The RFC 6381 codec string of the stream ("avc1.64001f"), for
    // WebCodecs' VideoDecoder.configure; empty before the first frame.
    [[nodiscard]] std::string codecString() const;

    // The encoders "auto" would choose from on this machine, in its order:
    // each one libavcodec has and that opened a small stream here.
    [[nodiscard]] static std::vector<std::string> available();

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

// Decodes an H.264 Annex-B stream frame by frame (tests and studies check
// the encoder with it). Each decode() takes one access unit in stream order.
class MARION_EXPORT H264Decoder {
public:
    H264Decoder();
    ~H264Decoder();
    H264Decoder(const H264Decoder&) = delete;
    H264Decoder& operator=(const H264Decoder&) = delete;

    // The picture of `unit` as RGBA8, top-down, at the coded size (even),
    // converted with the colour matrix and range the stream's VUI names. Throws ImageError when the
    // unit does not decode to a picture (corrupt, or a P-frame whose
    // reference is missing).
    [[nodiscard]] Image decode(std::span<const std::uint8_t> unit);

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

} // namespace marion
