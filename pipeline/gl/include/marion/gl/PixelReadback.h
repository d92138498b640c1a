#pragma once
// Read-back of rendered pixels through a ring of persistently mapped
// pixel-buffer objects (GL 4.4 / ARB_buffer_storage): start() queues the copy
// on the GPU and returns at once, so the next frame can be rendered while
// this one travels; wait() blocks on its fence and returns a view straight
// into the mapped buffer, no copy. The view's row order is BottomUp, as GL
// writes it, and says so; encoders read it upright.

#include <marion/core/Export.h>
#include <marion/core/Image.h>
#include <marion/gl/GlObject.h>
#include <marion/gl/RenderTarget.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace marion {

class MARION_EXPORT PixelReadback {
public:
    struct Ticket {
        std::size_t slot = 0;
        std::uint64_t serial = 0;
    };

    // A ring of `slots` buffers in the current context (at least 1).
    explicit PixelReadback(std::size_t slots = 2);
    ~PixelReadback();
    PixelReadback(const PixelReadback&) = delete;
    PixelReadback& operator=(const PixelReadback&) = delete;
    PixelReadback(PixelReadback&&) = delete;
    PixelReadback& operator=(PixelReadback&&) = delete;

    // Queues a read of colour attachment `attachment` of `target` as RGBA8.
    // Aborts when every slot is still held (call release() first).
    [[nodiscard]] Ticket start(const RenderTarget& target, std::size_t attachment = 0);
    // Blocks until the pixels of `ticket` are in memory and returns them; the
    // view stays valid until release(ticket). Throws GlError when the fence
    // fails or does not signal within `timeout`.
    [[nodiscard]] ImageView wait(Ticket ticket,
                                 std::chrono::nanoseconds timeout = std::chrono::seconds(10));
    // Gives the slot of `ticket` back to the ring.
    void release(Ticket ticket) noexcept;

    // Whether start() can be called now.
    [[nodiscard]] bool hasFreeSlot() const noexcept;
    // Whether every slot is free (nothing in flight or held by a reader).
    [[nodiscard]] bool idle() const noexcept;
    [[nodiscard]] std::size_t slotCount() const noexcept;

private:
    struct Slot;
    std::vector<Slot> mSlots;
    std::uint64_t mNextSerial = 1;
};

// Synchronous convenience for tests and tools: reads colour attachment
// `attachment` of `target` into an upright RGBA8 image.
[[nodiscard]] MARION_EXPORT Image readColour(const RenderTarget& target,
                                             std::size_t attachment = 0);

} // namespace marion
