#include "FrameCache.h"

#include <marion/core/Error.h>

#include <cmath>
#include <cstdio>

namespace marion::server {

FrameCache::FrameCache(std::size_t capacityBytes)
    : mCapacity(capacityBytes) {}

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
    const std::size_t bytes = frame.jpeg ? frame.jpeg->size() + key.size() : 0;
    if (keep && current && frame.jpeg && bytes <= mCapacity && !mIndex.contains(key)) {
        evictToFit(bytes);
        mLru.push_front({key, std::move(frame), bytes});
        mIndex.emplace(key, mLru.begin());
        mBytes += bytes;
    }
    return waiters;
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
            mShared,   mMisses, mEvictions,    mGeneration};
}

void FrameCache::evictToFit(std::size_t incoming) {
    while (!mLru.empty() && mBytes + incoming > mCapacity) {
        const Entry& last = mLru.back();
        mBytes -= last.bytes;
        mIndex.erase(last.key);
        mLru.pop_back();
        ++mEvictions;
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
