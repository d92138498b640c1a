#pragma once
// JPEG through libjpeg-turbo's TurboJPEG API (what the server sends) and PNG
// through libpng (lossless output for figures and golden images). Encoders
// read any row order and stride directly, without an intermediate copy.

#include <marion/core/Export.h>
#include <marion/core/Image.h>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <vector>

namespace marion {

enum class ChromaSubsampling : std::uint8_t { S444, S422, S420 };

struct JpegSettings {
    int quality = 85; // 1..100
    ChromaSubsampling subsampling = ChromaSubsampling::S420;
    // The accurate integer DCT instead of TurboJPEG's default fast one: on
    // AVX2 it costs no measurable time and gains up to 0.2 dB (bench/README.md).
    bool accurateDct = true;
};

// Reusable JPEG encoder, used by one thread at a time. With `threads` > 1
// it cuts a frame into horizontal strips of whole MCU rows, encodes them at
// once (the calling thread and threads - 1 helper threads of its own, each
// with its own TurboJPEG handle) and joins them into one baseline JPEG with
// a restart marker between strips: its pixels decode exactly as a one-piece
// encode's. Frames too small to gain stay in one piece (kMinStripPixels).
class MARION_EXPORT JpegEncoder {
public:
    // Below this many pixels a strip costs more in per-call set-up than its
    // share of the encode (bench/README.md, "The JPEG stage").
    static constexpr long kMinStripPixels = 48 * 1024;

    // Throws ImageError when TurboJPEG cannot be initialised or threads is
    // outside 1..64.
    explicit JpegEncoder(int threads = 1);
    ~JpegEncoder();
    JpegEncoder(const JpegEncoder&) = delete;
    JpegEncoder& operator=(const JpegEncoder&) = delete;
    JpegEncoder(JpegEncoder&&) noexcept;
    JpegEncoder& operator=(JpegEncoder&&) noexcept;

    // Encodes `image` into `out` (resized to the JPEG's length; its capacity
    // is reused across calls). Throws ImageError for an empty image, a quality
    // outside 1..100 or an encoder failure.
    void encode(const ImageView& image, const JpegSettings& settings,
                std::vector<std::uint8_t>& out);
    // Convenience: encodes into a new buffer.
    [[nodiscard]] std::vector<std::uint8_t> encode(const ImageView& image,
                                                   const JpegSettings& settings = {});

    // Threads that encode one frame, the caller included.
    [[nodiscard]] int threads() const noexcept;

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

// Decodes a JPEG into an RGBA8 image; throws ImageError naming what is wrong.
[[nodiscard]] MARION_EXPORT Image decodeJpeg(std::span<const std::uint8_t> jpeg);

// Encodes `image` as PNG (RGBA8, RGB8 or Gray8 as it is); throws ImageError.
[[nodiscard]] MARION_EXPORT std::vector<std::uint8_t> encodePng(const ImageView& image);
// Decodes a PNG into RGBA8; throws ImageError.
[[nodiscard]] MARION_EXPORT Image decodePng(std::span<const std::uint8_t> png);

// Writes `image` as JPEG or PNG, chosen by the extension of `path`
// (.jpg/.jpeg/.png, any case), atomically. Throws ImageError for another
// extension, IoError when the file cannot be written.
MARION_EXPORT void writeImageFile(const std::filesystem::path& path, const ImageView& image,
                                  const JpegSettings& jpeg = {});
// Reads a .jpg/.jpeg/.png file into RGBA8; throws ImageError or IoError.
[[nodiscard]] MARION_EXPORT Image readImageFile(const std::filesystem::path& path);

} // namespace marion
