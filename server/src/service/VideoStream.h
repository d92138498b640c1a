#pragma once
// One connection's H.264 stream (docs/protocol.md, "Codecs"): the encoder
// whose frames after the first are predicted from the one before. Whichever
// worker renders the connection's next frame encodes it on its encoder
// thread, under the stream's lock, and sends it before letting the lock go,
// so the access units leave in the order they were coded and the client's
// decoder never misses a reference. Thread-safe.

#include <marion/codec/VideoCodec.h>
#include <marion/core/Image.h>

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

namespace marion::server {

class VideoStream {
public:
    // Throws ImageError for options H264Encoder refuses.
    explicit VideoStream(H264Options options);

    // The next frame is an IDR: the client asked ("keyframe": true), or a
    // unit of the stream did not reach it.
    void requestKeyframe() noexcept { mKeyRequested.store(true); }

    struct Unit {
        std::vector<std::uint8_t> bytes; // one Annex-B access unit
        bool keyframe = false;
        double ms = 0.0; // conversion and encoding
    };
    // Encodes `pixels` at JPEG-equivalent `quality`, taking the stream's
    // lock into `order`, which holds it on return (also when this throws
    // ImageError: the next frame is then an IDR). The caller sends the unit
    // before it lets `order` go.
    [[nodiscard]] Unit encode(const ImageView& pixels, int quality,
                              std::unique_lock<std::mutex>& order);

    // The libavcodec encoder of the last frame ("libx264", "h264_nvenc").
    [[nodiscard]] std::string encoderName() const;
    [[nodiscard]] std::uint64_t frames() const noexcept { return mFrames.load(); }
    [[nodiscard]] std::uint64_t keyframes() const noexcept { return mKeyframes.load(); }

private:
    mutable std::mutex mMutex;
    H264Encoder mEncoder;
    std::string mName;
    std::atomic<bool> mKeyRequested{false};
    std::atomic<std::uint64_t> mFrames{0};
    std::atomic<std::uint64_t> mKeyframes{0};
};

} // namespace marion::server
