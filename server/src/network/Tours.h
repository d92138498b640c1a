#pragma once
// Guided tours (paper §7): one connection presents, any number join by the
// tour's id and receive the presenter's frames. Each frame is rendered once,
// for the presenter, and the same JPEG goes to every viewer; a viewer whose
// connection is slower than the tour skips frames (it keeps at most one
// unsent) instead of holding the tour or the other viewers back.

#include "FrameCache.h"
#include "Metrics.h"

#include <atomic>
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

class TourRegistry {
public:
    // A tour presented by `presenter`, under `wanted` (a client's id, checked
    // with isTourId) or, when empty, a new random id. One per presenter: a
    // second start returns the id it presents. Its viewers get every frame
    // sent to it. Nothing when another connection presents `wanted`.
    [[nodiscard]] std::optional<std::string> start(const std::shared_ptr<TourViewer>& presenter,
                                                   const std::string& wanted = {});
    // `viewer` joins tour `id`: the number of viewers now, or nothing when no
    // such tour runs. The tour's last frame, if any, is shown to it at once.
    [[nodiscard]] std::optional<std::size_t> join(const std::string& id,
                                                  const std::shared_ptr<TourViewer>& viewer);
    // `viewer` leaves tour `id` (no-op if it is not in it).
    void leave(const std::string& id, const TourViewer* viewer);
    // Ends the tour of `presenter`, telling every viewer `reason`; returns its
    // id, or empty when it presented none.
    std::string end(const TourViewer* presenter, const std::string& reason);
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
    };
    void tellPresenter(const Tour& tour);

    mutable std::mutex mMutex;
    std::unordered_map<std::string, Tour> mTours;
    std::unordered_map<const TourViewer*, std::string> mByPresenter;
    std::uint64_t mFramesPresented = 0;
    std::uint64_t mFramesSent = 0;
};

} // namespace marion::server
