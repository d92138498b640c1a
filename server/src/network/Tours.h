#pragma once
// Guided tours (paper §7): one connection presents, any number join by the
// tour's id and receive the presenter's frames. Each frame is rendered once,
// for the presenter, and the same JPEG goes to every viewer; a viewer whose
// connection is slower than the tour skips frames (it keeps at most one
// unsent) instead of holding the tour or the other viewers back.
//
// A viewer whose connection takes H.264 (its hello) gets the frames as
// access units of one stream per tour, encoded once for all such viewers
// (VideoStream). It joins on a keyframe: until one comes, and whenever it
// falls behind (a unit it could not take breaks its chain), it is shown the
// frame's JPEG instead, and the tour's next frame is an IDR (at once for a
// join, at most once a second for one that fell behind).
//
// A presenter may hold a key, a secret its tour's id is derived from
// (tourIdOfKey): only that key presents the tour, resumes it within a grace
// time after its presenter's connection was lost, or takes it over from a
// connection that has not been seen to close. A tour without a key (its id
// the server's) ends when its presenter's connection does.

#include "FrameCache.h"
#include "Metrics.h"
#include "VideoStream.h"

#include <boost/asio/steady_timer.hpp>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace marion::server {

// A frame of a tour as its viewers get it, shared by all of them: the JPEG
// every viewer can show and, while the tour has H.264 viewers, the same
// frame as the next access unit of the tour's stream (absent for a frame
// the stream did not encode: a cache hit, the last frame shown to a viewer
// that joins).
struct TourFrame {
    std::shared_ptr<const std::string> header; // the JPEG's "frame" message, with "tour"
    SharedJpeg jpeg;
    std::shared_ptr<const std::string> unitHeader; // null: no unit
    SharedJpeg unit;
    bool keyframe = false;
};

// A connection that can watch a tour.
class TourViewer {
public:
    virtual ~TourViewer() = default;
    // A frame of the tour. Replaces the viewer's unsent tour frame, if any.
    virtual void showTourFrame(const TourFrame& frame) = 0;
    // A "tour" text message (viewers joined, tour ended).
    virtual void sendTourText(std::string message) = 0;
};

// What one viewer takes of each tour frame: an H.264 viewer the unit while
// its chain is whole (every unit since a keyframe reached its queue), else
// the JPEG until a keyframe; a JPEG viewer the JPEG. On its connection's
// strand.
class TourChain {
public:
    explicit TourChain(bool video = false) noexcept
        : mVideo(video) {}
    struct Choice {
        bool unit = false;            // the frame's unit, else its JPEG
        bool requestKeyframe = false; // the chain is broken: ask the tour for an IDR
    };
    // The next frame. `unsent`: a tour frame waits unsent in the viewer's
    // queue, which the choice replaces.
    [[nodiscard]] Choice take(const TourFrame& frame, bool unsent) noexcept;
    // The viewer's decoder lost its place: JPEG until the next keyframe.
    void restart() noexcept { mNeedsKey = true; }
    [[nodiscard]] bool video() const noexcept { return mVideo; }

private:
    bool mVideo = false;
    bool mNeedsKey = true;
    bool mUnsentIsUnit = false; // what the unsent tour frame, if any, is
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
    // The tour's H.264 stream, made when its first H.264 viewer joins.
    using VideoFactory = std::function<std::shared_ptr<VideoStream>()>;
    // `viewer` joins tour `id` (again: the same as joining afresh): the
    // number of viewers now, or nothing when no such tour runs. The tour's
    // last frame, if any, is shown to it at once. With `video` it takes the
    // tour's H.264 stream, whose next frame is then an IDR; a stream that
    // cannot be made (`video` throws ImageError) leaves it on JPEG.
    struct Joined {
        std::size_t viewers = 0;
        bool video = false; // it takes the tour's H.264 stream
    };
    [[nodiscard]] std::optional<Joined> join(const std::string& id,
                                             const std::shared_ptr<TourViewer>& viewer,
                                             const VideoFactory& video = {});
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
    // The H.264 stream of the tour `presenter` presents, for its next frame;
    // null when it presents none or its tour has no H.264 viewers.
    [[nodiscard]] std::shared_ptr<VideoStream> videoOf(const TourViewer* presenter) const;
    // An H.264 viewer of tour `id` fell behind or lost its place: the tour's
    // next frame is an IDR, unless one was asked for within the last second.
    void requestKeyframe(const std::string& id);
    // The same frame as the next unit of the tour's stream (videoOf()).
    struct Unit {
        std::string header; // its "frame" message
        SharedJpeg bytes;
        bool keyframe = false;
    };
    // `presenter`'s frame: to every viewer of its tour, if it presents one.
    void present(const TourViewer* presenter, const std::string& header, const SharedJpeg& jpeg,
                 const Unit* unit = nullptr);
    [[nodiscard]] TourStats stats() const;

    // {"type":"tour","action":...,"tour":...} (+ "viewers" / "reason").
    [[nodiscard]] static std::string message(const char* action, const std::string& tour,
                                             std::optional<std::size_t> viewers = {},
                                             const std::string& reason = {});

private:
    struct Member {
        std::weak_ptr<TourViewer> viewer;
        bool video = false; // takes the tour's H.264 stream
    };
    struct Tour {
        std::string id;
        std::weak_ptr<TourViewer> presenter;
        std::vector<Member> viewers;
        std::shared_ptr<const std::string> lastHeader;
        SharedJpeg lastJpeg;
        bool keyed = false;
        // While it has H.264 viewers; when one that fell behind last asked
        // for a keyframe.
        std::shared_ptr<VideoStream> video;
        std::chrono::steady_clock::time_point lastKeyRequest{};
        // While the presenter's connection is lost: the timer that ends it,
        // and which suspension it is (a resumed and lost again tour has a
        // new one, so an old timer that fired late ends nothing).
        std::shared_ptr<boost::asio::steady_timer> graceTimer;
        std::uint64_t suspension = 0;
    };
    void tellPresenter(const Tour& tour);
    // Drops the members that have gone or are `viewer`, and the stream when
    // no H.264 viewer is left.
    static void forget(Tour& tour, const TourViewer* viewer);
    static std::vector<std::shared_ptr<TourViewer>> alive(const Tour& tour);
    // Ends tour `id` if it still waits in suspension `suspension`.
    void expire(const std::string& id, std::uint64_t suspension, double graceS);
    static void tellViewers(const Tour& tour, const std::string& text);

    mutable std::mutex mMutex;
    std::unordered_map<std::string, Tour> mTours;
    std::unordered_map<const TourViewer*, std::string> mByPresenter;
    std::uint64_t mFramesPresented = 0;
    std::uint64_t mFramesSent = 0;
    std::uint64_t mSuspensions = 0;
    std::uint64_t mKeyframeRequests = 0;
};

} // namespace marion::server
