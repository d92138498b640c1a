#include "Tours.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <bit>
#include <cstdio>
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

// FIPS 180-4 §4.2.2: the first 32 bits of the fractional parts of the cube
// roots of the first 64 primes.
constexpr std::array<std::uint32_t, 64> SHA256_K = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2};

void sha256Block(std::array<std::uint32_t, 8>& h, const unsigned char* block) {
    std::array<std::uint32_t, 64> w{};
    for (std::size_t i = 0; i < 16; ++i) {
        w[i] = (std::uint32_t{block[4 * i]} << 24U) | (std::uint32_t{block[4 * i + 1]} << 16U) |
               (std::uint32_t{block[4 * i + 2]} << 8U) | std::uint32_t{block[4 * i + 3]};
    }
    for (std::size_t i = 16; i < 64; ++i) {
        const std::uint32_t s0 =
            std::rotr(w[i - 15], 7) ^ std::rotr(w[i - 15], 18) ^ (w[i - 15] >> 3U);
        const std::uint32_t s1 =
            std::rotr(w[i - 2], 17) ^ std::rotr(w[i - 2], 19) ^ (w[i - 2] >> 10U);
        w[i] = w[i - 16] + s0 + w[i - 7] + s1;
    }
    std::array<std::uint32_t, 8> v = h;
    for (std::size_t i = 0; i < 64; ++i) {
        const std::uint32_t s1 = std::rotr(v[4], 6) ^ std::rotr(v[4], 11) ^ std::rotr(v[4], 25);
        const std::uint32_t ch = (v[4] & v[5]) ^ (~v[4] & v[6]);
        const std::uint32_t t1 = v[7] + s1 + ch + SHA256_K[i] + w[i];
        const std::uint32_t s0 = std::rotr(v[0], 2) ^ std::rotr(v[0], 13) ^ std::rotr(v[0], 22);
        const std::uint32_t maj = (v[0] & v[1]) ^ (v[0] & v[2]) ^ (v[1] & v[2]);
        std::rotate(v.rbegin(), v.rbegin() + 1, v.rend()); // v[i] = v[i - 1]
        v[4] += t1;
        v[0] = t1 + s0 + maj;
    }
    for (std::size_t i = 0; i < 8; ++i) {
        h[i] += v[i];
    }
}

} // namespace

std::string sha256Hex(std::string_view bytes) {
    // FIPS 180-4 §5.3.3: the first 32 bits of the fractional parts of the
    // square roots of the first 8 primes.
    std::array<std::uint32_t, 8> h = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                                      0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
    std::size_t whole = bytes.size() / 64 * 64;
    for (std::size_t at = 0; at < whole; at += 64) {
        sha256Block(h, reinterpret_cast<const unsigned char*>(bytes.data() + at));
    }
    // The rest, a 1 bit, zeros and the length in bits (§5.1.1): one block
    // or two.
    std::array<unsigned char, 128> tail{};
    const std::size_t rest = bytes.size() - whole;
    std::copy_n(bytes.data() + whole, rest, tail.begin());
    tail[rest] = 0x80;
    const std::size_t blocks = rest + 9 <= 64 ? 1 : 2;
    const std::uint64_t bits = static_cast<std::uint64_t>(bytes.size()) * 8U;
    for (std::size_t i = 0; i < 8; ++i) {
        tail[blocks * 64 - 1 - i] = static_cast<unsigned char>(bits >> (8U * i));
    }
    for (std::size_t b = 0; b < blocks; ++b) {
        sha256Block(h, tail.data() + b * 64);
    }
    std::string hex(64, '0');
    for (std::size_t i = 0; i < 8; ++i) {
        std::snprintf(hex.data() + 8 * i, 9, "%08x", static_cast<unsigned>(h[i]));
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
            mTours.emplace(id, Tour{id, presenter, {}, nullptr, nullptr, keyed, nullptr, 0});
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
            for (const std::weak_ptr<TourViewer>& weak : tour.viewers) {
                if (auto viewer = weak.lock()) {
                    viewers.push_back(std::move(viewer));
                }
            }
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

std::optional<std::size_t> TourRegistry::join(const std::string& id,
                                              const std::shared_ptr<TourViewer>& viewer) {
    std::shared_ptr<const std::string> header;
    SharedJpeg jpeg;
    std::size_t count = 0;
    bool waiting = false;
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
        waiting = tour.graceTimer != nullptr;
        tellPresenter(tour);
    }
    if (header && jpeg) {
        viewer->showTourFrame(header, jpeg);
    }
    if (waiting) {
        viewer->sendTourText(message("waiting", id, count));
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
        for (const std::weak_ptr<TourViewer>& weak : tour.viewers) {
            if (auto viewer = weak.lock()) {
                viewers.push_back(std::move(viewer));
            }
        }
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
    for (const std::weak_ptr<TourViewer>& weak : tour.viewers) {
        if (const auto viewer = weak.lock()) {
            viewer->sendTourText(text);
        }
    }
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
