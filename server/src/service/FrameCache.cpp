#include "FrameCache.h"

#include <marion/core/Error.h>

#include <cmath>
#include <cstdio>

namespace marion::server {

FrameCache::FrameCache(std::size_t capacityBytes, NearDuplicate duplicate)
    : mCapacity(capacityBytes)
    , mDuplicate(duplicate) {}

FrameCache::Lookup FrameCache::lookup(const std::string& key, FrameWaiter waiter) {
    const std::lock_guard lock(mMutex);
    if (const auto found = mIndex.find(key); found != mIndex.end()) {
        mLru.splice(mLru.begin(), mLru, found->second);
        ++mHits;
        return {Outcome::Hit, found->second->frame};
    }
    if (const auto flying = mInFlight.find(key); flying != mInFlight.end()) {
        flying->second.push_back(std::move(waiter));
        ++mShared;
        return {Outcome::Joined, {}};
    }
    mInFlight.emplace(key, std::vector<FrameWaiter>{});
    ++mMisses;
    return {Outcome::Lead, {}};
}

std::optional<NearFrame> FrameCache::nearest(const std::string& key, const Camera& camera,
                                             double maxDegrees, double maxDolly) {
    const std::lock_guard lock(mMutex);
    const auto views = mViews.find(viewKeyOf(key));
    if (views == mViews.end()) {
        return std::nullopt;
    }
    std::optional<std::list<Entry>::iterator> best;
    CameraOffset bestOffset;
    for (const auto& entry : views->second) {
        const CameraOffset offset = cameraOffset(entry->frame.warp->camera, camera);
        if (!offset.within(maxDegrees, maxDolly)) {
            continue;
        }
        if (!best || offset.degrees < bestOffset.degrees ||
            (offset.degrees == bestOffset.degrees && offset.dolly < bestOffset.dolly)) {
            best = entry;
            bestOffset = offset;
        }
    }
    if (!best) {
        return std::nullopt;
    }
    mLru.splice(mLru.begin(), mLru, *best);
    return NearFrame{(*best)->frame, bestOffset};
}

std::vector<FrameWaiter> FrameCache::complete(const std::string& key, CachedFrame frame,
                                              bool keep) {
    const std::lock_guard lock(mMutex);
    std::vector<FrameWaiter> waiters;
    if (const auto flying = mInFlight.find(key); flying != mInFlight.end()) {
        waiters = std::move(flying->second);
        mInFlight.erase(flying);
    }
    // A key of an older generation can never be asked for again.
    const bool current = key.starts_with("g" + std::to_string(mGeneration) + "|");
    if (!keep || !current || !frame.jpeg || mIndex.contains(key)) {
        return waiters;
    }
    const auto bytesOf = [&](const CachedFrame& f) {
        return f.jpeg->size() + key.size() +
               (f.warp ? f.warp->depth.size() * sizeof(std::uint16_t) + sizeof(WarpSource) : 0);
    };
    // The depth is most of a warpable frame's bytes: a frame too large with
    // it is kept without it.
    if (frame.warp && bytesOf(frame) > mCapacity) {
        frame.warp.reset();
    }
    std::string viewKey = frame.warp ? viewKeyOf(key) : std::string();
    if (!viewKey.empty() && (mDuplicate.degrees > 0.0 || mDuplicate.dolly > 0.0)) {
        if (const auto views = mViews.find(viewKey); views != mViews.end()) {
            for (const auto& entry : views->second) {
                if (cameraOffset(entry->frame.warp->camera, frame.warp->camera)
                        .within(mDuplicate.degrees, mDuplicate.dolly)) {
                    // Its JPEG still answers an exact repeat; as a source,
                    // the one kept serves its neighbourhood.
                    ++mNearDuplicates;
                    frame.warp.reset();
                    viewKey.clear();
                    break;
                }
            }
        }
    }
    const std::size_t bytes = bytesOf(frame);
    if (bytes > mCapacity) {
        return waiters;
    }
    evictToFit(bytes);
    mLru.push_front({key, viewKey, std::move(frame), bytes});
    mIndex.emplace(key, mLru.begin());
    if (!viewKey.empty()) {
        mViews[viewKey].push_back(mLru.begin());
    }
    mBytes += bytes;
    return waiters;
}

bool FrameCache::waited(const std::string& key) const {
    const std::lock_guard lock(mMutex);
    const auto it = mInFlight.find(key);
    return it != mInFlight.end() && !it->second.empty();
}

std::vector<FrameWaiter> FrameCache::abandon(const std::string& key) {
    const std::lock_guard lock(mMutex);
    std::vector<FrameWaiter> waiters;
    if (const auto flying = mInFlight.find(key); flying != mInFlight.end()) {
        waiters = std::move(flying->second);
        mInFlight.erase(flying);
    }
    return waiters;
}

std::optional<std::uint64_t> FrameCache::leave(const std::string& key,
                                               const RenderMailbox* mailbox) {
    const std::lock_guard lock(mMutex);
    const auto flying = mInFlight.find(key);
    if (flying == mInFlight.end()) {
        return std::nullopt;
    }
    std::vector<FrameWaiter>& waiters = flying->second;
    for (auto it = waiters.begin(); it != waiters.end(); ++it) {
        if (it->mailbox.get() == mailbox) {
            const std::uint64_t id = it->message.id;
            waiters.erase(it);
            return id;
        }
    }
    return std::nullopt;
}

void FrameCache::invalidate() {
    const std::lock_guard lock(mMutex);
    mLru.clear();
    mIndex.clear();
    mViews.clear();
    mBytes = 0;
    ++mGeneration;
}

std::uint64_t FrameCache::generation() const {
    const std::lock_guard lock(mMutex);
    return mGeneration;
}

FrameCacheStats FrameCache::stats() const {
    const std::lock_guard lock(mMutex);
    return {mCapacity, mBytes,  mIndex.size(), mInFlight.size(), mHits,
            mShared,   mMisses, mEvictions,    mGeneration,      mNearDuplicates};
}

void FrameCache::evictToFit(std::size_t incoming) {
    while (!mLru.empty() && mBytes + incoming > mCapacity) {
        forget(mLru.back());
        mLru.pop_back();
        ++mEvictions;
    }
}

void FrameCache::forget(const Entry& entry) {
    mBytes -= entry.bytes;
    mIndex.erase(entry.key);
    if (entry.viewKey.empty()) {
        return;
    }
    const auto views = mViews.find(entry.viewKey);
    if (views == mViews.end()) {
        return;
    }
    std::erase_if(views->second, [&](const auto& it) { return &*it == &entry; });
    if (views->second.empty()) {
        mViews.erase(views);
    }
}

namespace {

void appendQuantised(std::string& key, double value, double step) {
    // Integral steps: values within half a step share a key. -0 and 0 agree.
    const double q = std::round(value / step);
    char text[32];
    std::snprintf(text, sizeof text, "%.0f,", q == 0.0 ? 0.0 : q);
    key += text;
}

} // namespace

std::string viewKeyOf(const std::string& key) {
    // The camera is the section after "|c", before the next "|": the
    // sections before it (generation, size, quality, preset) hold no "|c".
    const std::size_t camera = key.find("|c");
    if (camera == std::string::npos) {
        return {};
    }
    const std::size_t end = key.find('|', camera + 2);
    return key.substr(0, camera) + "|c*" + (end == std::string::npos ? "" : key.substr(end));
}

std::string frameKey(const RenderMessage& message,
                     const std::shared_ptr<const ParameterSchema>& schema, float cellSize,
                     int defaultQuality, std::uint64_t generation) {
    ParameterSet parameters(schema);
    try {
        for (const auto& [name, value] : message.params) {
            parameters.set(name, value);
        }
    } catch (const ConfigError&) {
        return {};
    }
    std::string key = "g" + std::to_string(generation) + "|" + std::to_string(message.width) + "x" +
                      std::to_string(message.height) + "|q";
    key += message.quality ? std::to_string(*message.quality)
                           : "default" + std::to_string(defaultQuality);
    key += "|p";
    key += message.preset ? qualityPresetName(*message.preset) : "-";
    key += "|c";
    if (message.camera) {
        const Camera& c = *message.camera;
        const double step = std::max(1e-6, static_cast<double>(cellSize) * 1e-5);
        for (int i = 0; i < 3; ++i) {
            appendQuantised(key, static_cast<double>(c.eye[i]), step);
        }
        for (int i = 0; i < 3; ++i) {
            appendQuantised(key, static_cast<double>(c.target[i]), step);
        }
        const glm::vec3 up = glm::normalize(c.up);
        for (int i = 0; i < 3; ++i) {
            appendQuantised(key, static_cast<double>(up[i]), 1e-5);
        }
        appendQuantised(key, static_cast<double>(c.fovDeg), 1e-4);
    } else {
        key += "framing"; // the framing camera of this size, fixed per dataset
    }
    key += "|";
    key += parameters.canonical();
    return key;
}

} // namespace marion::server
