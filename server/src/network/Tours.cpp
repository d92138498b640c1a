#include "Tours.h"

#include <marion/core/Error.h>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <openssl/sha.h>
#include <random>

namespace marion::server {

using nlohmann::json;

namespace {

// 16 hex digits from the system's entropy: not guessable by other clients.
std::string newTourId() {
    static std::mutex mutex;
    static std::random_device device;
    const std::lock_guard lock(mutex);
    const std::uint64_t value = (static_cast<std::uint64_t>(device()) << 32U) ^ device();
    char text[17];
    std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(value));
    return text;
}

} // namespace

std::string sha256Hex(std::string_view bytes) {
    std::array<unsigned char, SHA256_DIGEST_LENGTH> digest{};
    SHA256(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(), digest.data());
    std::string hex(2 * digest.size(), '0');
    for (std::size_t i = 0; i < digest.size(); ++i) {
        std::snprintf(hex.data() + 2 * i, 3, "%02x", static_cast<unsigned>(digest[i]));
    }
    return hex;
}

std::string tourIdOfKey(std::string_view key) {
    return sha256Hex(key).substr(0, 16);
}

std::string TourRegistry::message(const char* action, const std::string& tour,
                                  std::optional<std::size_t> viewers, const std::string& reason) {
    json out = {{"type", "tour"}, {"action", action}, {"tour", tour}};
    if (tour.empty()) {
        out["tour"] = nullptr;
    }
    if (viewers) {
        out["viewers"] = *viewers;
    }
    if (!reason.empty()) {
        out["reason"] = reason;
    }
    return out.dump();
}

bool isTourId(std::string_view id) noexcept {
    return id.size() == 16 && id.find_first_not_of("0123456789abcdef") == std::string_view::npos;
}

TourStart TourRegistry::start(const std::shared_ptr<TourViewer>& presenter,
                              const std::string& wanted, bool keyed) {
    std::vector<std::shared_ptr<TourViewer>> viewers;
    TourStart result;
    {
        const std::lock_guard lock(mMutex);
        if (const auto it = mByPresenter.find(presenter.get()); it != mByPresenter.end()) {
            result.outcome = TourStart::Outcome::Again;
            result.id = it->second;
            result.viewers = mTours.at(it->second).viewers.size();
            return result;
        }
        std::string id = wanted;
        if (id.empty()) {
            id = newTourId();
            while (mTours.contains(id)) {
                id = newTourId();
            }
            keyed = false;
        }
        result.id = id;
        const auto found = mTours.find(id);
        if (found == mTours.end()) {
            mTours.emplace(id, Tour{.id = id, .presenter = presenter, .keyed = keyed});
            mByPresenter.emplace(presenter.get(), id);
            return result;
        }
        Tour& tour = found->second;
        if (!tour.keyed || !keyed) {
            result.outcome = TourStart::Outcome::Taken;
            return result;
        }
        result.previous = tour.presenter.lock();
        if (result.previous) {
            result.outcome = TourStart::Outcome::TookOver;
            mByPresenter.erase(result.previous.get());
        } else {
            result.outcome = TourStart::Outcome::Resumed;
            if (tour.graceTimer) {
                tour.graceTimer->cancel();
                tour.graceTimer.reset();
            }
            viewers = alive(tour);
        }
        tour.presenter = presenter;
        mByPresenter.emplace(presenter.get(), id);
        result.viewers = tour.viewers.size();
    }
    const std::string resumed = message("resumed", result.id, result.viewers);
    for (const std::shared_ptr<TourViewer>& viewer : viewers) {
        viewer->sendTourText(resumed);
    }
    return result;
}

TourChain::Choice TourChain::take(const TourFrame& frame, bool unsent) noexcept {
    Choice choice;
    if (!mVideo) {
        return choice;
    }
    // A keyframe starts a chain whatever waits; a predicted unit continues
    // one only right behind what was queued before it.
    choice.unit = frame.unit && (frame.keyframe || (!mNeedsKey && !unsent));
    const bool replacesUnit = unsent && mUnsentIsUnit;
    if ((frame.unit && !choice.unit) || (replacesUnit && !(choice.unit && frame.keyframe))) {
        // A unit the decoder will never get: the next must be a keyframe.
        mNeedsKey = true;
    }
    if (choice.unit && frame.keyframe) {
        mNeedsKey = false;
    }
    mUnsentIsUnit = choice.unit;
    choice.requestKeyframe = mNeedsKey && frame.unit;
    return choice;
}

std::optional<TourRegistry::Joined> TourRegistry::join(const std::string& id,
                                                       const std::shared_ptr<TourViewer>& viewer,
                                                       const VideoFactory& video) {
    TourFrame last;
    Joined joined;
    bool waiting = false;
    {
        const std::lock_guard lock(mMutex);
        const auto it = mTours.find(id);
        if (it == mTours.end()) {
            return std::nullopt;
        }
        Tour& tour = it->second;
        forget(tour, viewer.get());
        Member member{viewer, false};
        if (video) {
            try {
                if (!tour.video) {
                    tour.video = video();
                }
                // Its chain starts at the next frame (which counts as the
                // second's request: the frames already on their way ask too).
                tour.video->requestKeyframe();
                tour.lastKeyRequest = std::chrono::steady_clock::now();
                member.video = true;
            } catch (const ImageError& error) {
                spdlog::warn("tour {}: no H.264 stream for its viewers ({}); they get JPEG", id,
                             error.what());
            }
        }
        joined.video = member.video;
        tour.viewers.push_back(std::move(member));
        joined.viewers = tour.viewers.size();
        last.header = tour.lastHeader;
        last.jpeg = tour.lastJpeg;
        waiting = tour.graceTimer != nullptr;
        tellPresenter(tour);
    }
    if (last.header && last.jpeg) {
        viewer->showTourFrame(last);
    }
    if (waiting) {
        viewer->sendTourText(message("waiting", id, joined.viewers));
    }
    return joined;
}

void TourRegistry::leave(const std::string& id, const TourViewer* viewer) {
    const std::lock_guard lock(mMutex);
    const auto it = mTours.find(id);
    if (it == mTours.end()) {
        return;
    }
    Tour& tour = it->second;
    const std::size_t before = tour.viewers.size();
    forget(tour, viewer);
    if (tour.viewers.size() != before) {
        tellPresenter(tour);
    }
}

std::string TourRegistry::end(const TourViewer* presenter, const std::string& reason) {
    Tour tour;
    {
        const std::lock_guard lock(mMutex);
        const auto it = mByPresenter.find(presenter);
        if (it == mByPresenter.end()) {
            return {};
        }
        const auto found = mTours.find(it->second);
        tour = std::move(found->second);
        mTours.erase(found);
        mByPresenter.erase(it);
    }
    tellViewers(tour, message("ended", tour.id, std::nullopt, reason));
    return tour.id;
}

bool TourRegistry::suspend(const TourViewer* presenter, std::chrono::duration<double> grace,
                           const boost::asio::any_io_executor& executor) {
    std::string text;
    std::vector<std::shared_ptr<TourViewer>> viewers;
    {
        const std::lock_guard lock(mMutex);
        const auto it = mByPresenter.find(presenter);
        if (it == mByPresenter.end() || grace.count() <= 0.0) {
            return false;
        }
        Tour& tour = mTours.at(it->second);
        if (!tour.keyed) {
            return false;
        }
        mByPresenter.erase(it);
        tour.presenter.reset();
        tour.suspension = ++mSuspensions;
        tour.graceTimer = std::make_shared<boost::asio::steady_timer>(
            executor, std::chrono::duration_cast<std::chrono::steady_clock::duration>(grace));
        // The timer holds no reference to itself: the tour owns it, and a
        // resume cancels it. The registry outlives the server's io_context
        // runs (both are ServerState's).
        tour.graceTimer->async_wait([this, id = tour.id, suspension = tour.suspension,
                                     seconds = grace.count()](boost::system::error_code error) {
            if (!error) {
                expire(id, suspension, seconds);
            }
        });
        json out = json::parse(message("waiting", tour.id, tour.viewers.size()));
        out["grace_s"] = grace.count();
        text = out.dump();
        viewers = alive(tour);
    }
    for (const std::shared_ptr<TourViewer>& viewer : viewers) {
        viewer->sendTourText(text);
    }
    return true;
}

void TourRegistry::expire(const std::string& id, std::uint64_t suspension, double graceS) {
    Tour tour;
    {
        const std::lock_guard lock(mMutex);
        const auto it = mTours.find(id);
        if (it == mTours.end() || it->second.suspension != suspension || !it->second.graceTimer) {
            return;
        }
        tour = std::move(it->second);
        mTours.erase(it);
    }
    char seconds[32];
    std::snprintf(seconds, sizeof seconds, "%g", graceS);
    tellViewers(tour, message("ended", tour.id, std::nullopt,
                              std::string("the presenter's connection was lost and it did not "
                                          "come back within ") +
                                  seconds + " s"));
}

void TourRegistry::tellViewers(const Tour& tour, const std::string& text) {
    for (const std::shared_ptr<TourViewer>& viewer : alive(tour)) {
        viewer->sendTourText(text);
    }
}

void TourRegistry::forget(Tour& tour, const TourViewer* viewer) {
    std::erase_if(tour.viewers, [&](const Member& member) {
        const auto alive = member.viewer.lock();
        return !alive || alive.get() == viewer;
    });
    if (std::none_of(tour.viewers.begin(), tour.viewers.end(),
                     [](const Member& member) { return member.video; })) {
        tour.video.reset();
    }
}

std::vector<std::shared_ptr<TourViewer>> TourRegistry::alive(const Tour& tour) {
    std::vector<std::shared_ptr<TourViewer>> viewers;
    for (const Member& member : tour.viewers) {
        if (auto viewer = member.viewer.lock()) {
            viewers.push_back(std::move(viewer));
        }
    }
    return viewers;
}

std::shared_ptr<VideoStream> TourRegistry::videoOf(const TourViewer* presenter) const {
    const std::lock_guard lock(mMutex);
    const auto it = mByPresenter.find(presenter);
    return it == mByPresenter.end() ? nullptr : mTours.at(it->second).video;
}

void TourRegistry::requestKeyframe(const std::string& id) {
    // A viewer that keeps falling behind would otherwise make every frame an
    // IDR for all: it gets JPEGs in between.
    constexpr auto interval = std::chrono::seconds(1);
    const std::lock_guard lock(mMutex);
    const auto it = mTours.find(id);
    if (it == mTours.end() || !it->second.video) {
        return;
    }
    const auto now = std::chrono::steady_clock::now();
    if (now - it->second.lastKeyRequest >= interval) {
        it->second.lastKeyRequest = now;
        it->second.video->requestKeyframe();
        ++mKeyframeRequests;
    }
}

void TourRegistry::present(const TourViewer* presenter, const std::string& header,
                           const SharedJpeg& jpeg, const Unit* unit) {
    std::vector<std::shared_ptr<TourViewer>> viewers;
    TourFrame frame;
    {
        const std::lock_guard lock(mMutex);
        const auto it = mByPresenter.find(presenter);
        if (it == mByPresenter.end()) {
            return;
        }
        Tour& tour = mTours.at(it->second);
        const auto withTour = [&](const std::string& text) {
            json message = json::parse(text);
            message["tour"] = tour.id;
            return std::make_shared<const std::string>(
                message.dump(-1, ' ', false, json::error_handler_t::replace));
        };
        frame.header = withTour(header);
        frame.jpeg = jpeg;
        if (unit) {
            frame.unitHeader = withTour(unit->header);
            frame.unit = unit->bytes;
            frame.keyframe = unit->keyframe;
        }
        tour.lastHeader = frame.header;
        tour.lastJpeg = jpeg;
        viewers = alive(tour);
        ++mFramesPresented;
        mFramesSent += viewers.size();
    }
    // Outside the lock: each viewer only posts to its own connection.
    for (const std::shared_ptr<TourViewer>& viewer : viewers) {
        viewer->showTourFrame(frame);
    }
}

TourStats TourRegistry::stats() const {
    const std::lock_guard lock(mMutex);
    TourStats stats;
    stats.tours = mTours.size();
    for (const auto& [id, tour] : mTours) {
        stats.viewers += tour.viewers.size();
    }
    stats.framesPresented = mFramesPresented;
    stats.framesSent = mFramesSent;
    stats.keyframeRequests = mKeyframeRequests;
    return stats;
}

void TourRegistry::tellPresenter(const Tour& tour) {
    if (const auto presenter = tour.presenter.lock()) {
        presenter->sendTourText(message("viewers", tour.id, tour.viewers.size()));
    }
}

} // namespace marion::server
