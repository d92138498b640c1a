#include "VideoStream.h"

#include <chrono>
#include <utility>

namespace marion::server {

VideoStream::VideoStream(H264Options options)
    : mEncoder(std::move(options)) {}

VideoStream::Unit VideoStream::encode(const ImageView& pixels, int quality,
                                      std::unique_lock<std::mutex>& order) {
    order = std::unique_lock(mMutex);
    const auto start = std::chrono::steady_clock::now();
    Unit unit;
    AccessUnit coded;
    const bool keyframe = mKeyRequested.exchange(false);
    try {
        mEncoder.encode(pixels, quality, keyframe, coded);
    } catch (...) {
        mKeyRequested.store(true);
        throw;
    }
    unit.bytes = std::move(coded.bytes);
    unit.keyframe = coded.keyframe;
    unit.ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    mName = mEncoder.name();
    mFrames.fetch_add(1);
    if (unit.keyframe) {
        mKeyframes.fetch_add(1);
    }
    return unit;
}

std::string VideoStream::encoderName() const {
    const std::lock_guard lock(mMutex);
    return mName;
}

} // namespace marion::server
