#include "Tours.h"

#include <nlohmann/json.hpp>

#include <algorithm>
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

std::optional<std::string> TourRegistry::start(const std::shared_ptr<TourViewer>& presenter,
                                               const std::string& wanted) {
    const std::lock_guard lock(mMutex);
    if (const auto it = mByPresenter.find(presenter.get()); it != mByPresenter.end()) {
        return it->second;
    }
    std::string id = wanted;
    if (id.empty()) {
        id = newTourId();
        while (mTours.contains(id)) {
            id = newTourId();
        }
    } else if (mTours.contains(id)) {
        return std::nullopt;
    }
    mTours.emplace(id, Tour{id, presenter, {}, nullptr, nullptr});
    mByPresenter.emplace(presenter.get(), id);
    return id;
}

std::optional<std::size_t> TourRegistry::join(const std::string& id,
                                              const std::shared_ptr<TourViewer>& viewer) {
    std::shared_ptr<const std::string> header;
    SharedJpeg jpeg;
    std::size_t count = 0;
    {
        const std::lock_guard lock(mMutex);
        const auto it = mTours.find(id);
        if (it == mTours.end()) {
            return std::nullopt;
        }
        Tour& tour = it->second;
        std::erase_if(tour.viewers, [&](const std::weak_ptr<TourViewer>& v) {
            const auto alive = v.lock();
            return !alive || alive == viewer;
        });
        tour.viewers.push_back(viewer);
        count = tour.viewers.size();
        header = tour.lastHeader;
        jpeg = tour.lastJpeg;
        tellPresenter(tour);
    }
    if (header && jpeg) {
        viewer->showTourFrame(header, jpeg);
    }
    return count;
}

void TourRegistry::leave(const std::string& id, const TourViewer* viewer) {
    const std::lock_guard lock(mMutex);
    const auto it = mTours.find(id);
    if (it == mTours.end()) {
        return;
    }
    Tour& tour = it->second;
    const std::size_t before = tour.viewers.size();
    std::erase_if(tour.viewers, [&](const std::weak_ptr<TourViewer>& v) {
        const auto alive = v.lock();
        return !alive || alive.get() == viewer;
    });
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
    const std::string ended = message("ended", tour.id, std::nullopt, reason);
    for (const std::weak_ptr<TourViewer>& weak : tour.viewers) {
        if (const auto viewer = weak.lock()) {
            viewer->sendTourText(ended);
        }
    }
    return tour.id;
}

void TourRegistry::present(const TourViewer* presenter, const std::string& header,
                           const SharedJpeg& jpeg) {
    std::vector<std::shared_ptr<TourViewer>> viewers;
    std::shared_ptr<const std::string> tourHeader;
    {
        const std::lock_guard lock(mMutex);
        const auto it = mByPresenter.find(presenter);
        if (it == mByPresenter.end()) {
            return;
        }
        Tour& tour = mTours.at(it->second);
        json frame = json::parse(header);
        frame["tour"] = tour.id;
        tourHeader = std::make_shared<const std::string>(
            frame.dump(-1, ' ', false, json::error_handler_t::replace));
        tour.lastHeader = tourHeader;
        tour.lastJpeg = jpeg;
        for (const std::weak_ptr<TourViewer>& weak : tour.viewers) {
            if (auto viewer = weak.lock()) {
                viewers.push_back(std::move(viewer));
            }
        }
        ++mFramesPresented;
        mFramesSent += viewers.size();
    }
    // Outside the lock: each viewer only posts to its own connection.
    for (const std::shared_ptr<TourViewer>& viewer : viewers) {
        viewer->showTourFrame(tourHeader, jpeg);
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
    return stats;
}

void TourRegistry::tellPresenter(const Tour& tour) {
    if (const auto presenter = tour.presenter.lock()) {
        presenter->sendTourText(message("viewers", tour.id, tour.viewers.size()));
    }
}

} // namespace marion::server
