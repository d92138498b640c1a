#pragma once
// Guided tours (paper §7): one connection presents, any number join by the
// tour's id and receive the presenter's frames. Each frame is rendered once,
// for the presenter, and the same JPEG goes to every viewer; a viewer whose
// connection is slower than the tour skips frames (it keeps at most one
// unsent) instead of holding the tour or the other viewers back.
//
// A presenter may hold a key, a secret its tour's id is derived from
// (tourIdOfKey): only that key presents the tour, resumes it within a grace
// time after its presenter's connection was lost, or takes it over from a
// connection that has not been seen to close. A tour without a key (its id
// the server's) ends when its presenter's connection does.

#include "FrameCache.h"
#include "Metrics.h"

#include <boost/asio/steady_timer.hpp>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace marion::server {

// A connection that can watch a tour.
class TourViewer {
public:
    virtual ~TourViewer() = default;
    // A frame of the tour: its header (with "tour") and JPEG, both shared by
    // every viewer. Replaces the viewer's unsent tour frame, if any.
    virtual void showTourFrame(std::shared_ptr<const std::string> header, SharedJpeg jpeg) = 0;
    // A "tour" text message (viewers joined, tour ended).
    virtual void sendTourText(std::string message) = 0;
};

// Whether `id` is a tour id as the server makes them and accepts them from a
// client: 16 lowercase hex digits.
[[nodiscard]] bool isTourId(std::string_view id) noexcept;

// The SHA-256 (FIPS 180-4, OpenSSL's) of `bytes`, as 64 lowercase hex digits.
[[nodiscard]] std::string sha256Hex(std::string_view bytes);
// The id of the tour presented with `key`: the first 16 hex digits of the
// SHA-256 of its text. Finding another key for an id takes some 2^64 hashes.
[[nodiscard]] std::string tourIdOfKey(std::string_view key);

// What TourRegistry::start did.
struct TourStart {
    enum class Outcome : std::uint8_t {
        Started,  // a new tour
        Again,    // the presenter presents it already
        Resumed,  // its presenter's connection had been lost: now this one
        TookOver, // presented by `previous`, which presents it no more
        Taken,    // presented by another connection, and no key says it is ours
    };
    Outcome outcome = Outcome::Started;
    std::string id;
    std::size_t viewers = 0;
    std::shared_ptr<TourViewer> previous; // for TookOver
};

class TourRegistry {
public:
    // A tour presented by `presenter`, under `wanted` (a client's id, checked
    // with isTourId) or, when empty, a new random id. `keyed`: the caller has
    // checked that `wanted` is tourIdOfKey of the client's key, so a keyed
    // tour of that id is resumed or taken over. One per presenter: a second
    // start returns the id it presents. Its viewers get every frame sent to
    // it.
    [[nodiscard]] TourStart start(const std::shared_ptr<TourViewer>& presenter,
                                  const std::string& wanted = {}, bool keyed = false);
    // `viewer` joins tour `id`: the number of viewers now, or nothing when no
    // such tour runs. The tour's last frame, if any, is shown to it at once.
    [[nodiscard]] std::optional<std::size_t> join(const std::string& id,
                                                  const std::shared_ptr<TourViewer>& viewer);
    // `viewer` leaves tour `id` (no-op if it is not in it).
    void leave(const std::string& id, const TourViewer* viewer);
    // Ends the tour of `presenter`, telling every viewer `reason`; returns its
    // id, or empty when it presented none.
    std::string end(const TourViewer* presenter, const std::string& reason);
    // `presenter`'s connection was lost: a keyed tour waits `grace` for a
    // start with its key (a timer on `executor`), its viewers told
    // "waiting", and then ends. False (nothing done) for a tour without a
    // key, a zero grace or when `presenter` presents none: end() it.
    bool suspend(const TourViewer* presenter, std::chrono::duration<double> grace,
                 const boost::asio::any_io_executor& executor);
    // `presenter`'s frame: to every viewer of its tour, if it presents one.
    void present(const TourViewer* presenter, const std::string& header, const SharedJpeg& jpeg);
    [[nodiscard]] TourStats stats() const;

    // {"type":"tour","action":...,"tour":...} (+ "viewers" / "reason").
    [[nodiscard]] static std::string message(const char* action, const std::string& tour,
                                             std::optional<std::size_t> viewers = {},
                                             const std::string& reason = {});

private:
    struct Tour {
        std::string id;
        std::weak_ptr<TourViewer> presenter;
        std::vector<std::weak_ptr<TourViewer>> viewers;
        std::shared_ptr<const std::string> lastHeader;
        SharedJpeg lastJpeg;
        bool keyed = false;
        // While the presenter's connection is lost: the timer that ends it,
        // and which suspension it is (a resumed and lost again tour has a
        // new one, so an old timer that fired late ends nothing).
        std::shared_ptr<boost::asio::steady_timer> graceTimer;
        std::uint64_t suspension = 0;
    };
    void tellPresenter(const Tour& tour);
    // Ends tour `id` if it still waits in suspension `suspension`.
    void expire(const std::string& id, std::uint64_t suspension, double graceS);
    static void tellViewers(const Tour& tour, const std::string& text);

    mutable std::mutex mMutex;
    std::unordered_map<std::string, Tour> mTours;
    std::unordered_map<const TourViewer*, std::string> mByPresenter;
    std::uint64_t mFramesPresented = 0;
    std::uint64_t mFramesSent = 0;
    std::uint64_t mSuspensions = 0;
};

} // namespace marion::server
