#include <marion/core/Assert.h>
#include <marion/core/Error.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/PixelReadback.h>

#include <algorithm>
#include <string>

namespace marion {

struct PixelReadback::Slot {
    enum class State : std::uint8_t { Free, Pending, Ready };

    gl::Buffer buffer{gl::NoCreate};
    const std::uint8_t* mapped = nullptr;
    std::size_t capacity = 0;
    GLsync fence = nullptr;
    State state = State::Free;
    std::uint64_t serial = 0;
    int width = 0;
    int height = 0;
    std::ptrdiff_t stride = 0;
};

namespace {
// Persistent + coherent: the CPU may read the mapping once the fence has
// signalled, from any thread, with no unmap/remap per frame. Client storage
// asks for system memory, which is where read-back data has to end up anyway.
constexpr GLbitfield MAP_FLAGS = GL_MAP_READ_BIT | GL_MAP_PERSISTENT_BIT | GL_MAP_COHERENT_BIT;
} // namespace

PixelReadback::PixelReadback(std::size_t slots)
    : mSlots(slots) {
    MARION_ASSERT(slots >= 1, "PixelReadback::PixelReadback(): needs at least one slot");
}

PixelReadback::~PixelReadback() {
    for (Slot& slot : mSlots) {
        if (slot.fence != nullptr) {
            glDeleteSync(slot.fence);
        }
    }
}

PixelReadback::Ticket PixelReadback::start(const RenderTarget& target, std::size_t attachment) {
    const auto free = std::find_if(mSlots.begin(), mSlots.end(), [](const Slot& slot) {
        return slot.state == Slot::State::Free;
    });
    MARION_ASSERT(free != mSlots.end(), "PixelReadback::start(): every slot is still held");
    MARION_ASSERT(attachment < target.desc().colour.size(),
                  "PixelReadback::start(): the target has no such colour attachment");
    Slot& slot = *free;

    const Extent size = target.size();
    // RGBA8 rows are a multiple of 4 bytes, which is exactly GL_PACK_ALIGNMENT
    // 4: state it anyway so no earlier glPixelStorei can change the layout.
    slot.stride = std::ptrdiff_t{size.width} * 4;
    const auto bytes =
        static_cast<std::size_t>(slot.stride) * static_cast<std::size_t>(size.height);
    if (slot.capacity < bytes) {
        slot.buffer = gl::Buffer{};
        glNamedBufferStorage(slot.buffer.id(), static_cast<GLsizeiptr>(bytes), nullptr,
                             MAP_FLAGS | GL_CLIENT_STORAGE_BIT);
        slot.mapped = static_cast<const std::uint8_t*>(
            glMapNamedBufferRange(slot.buffer.id(), 0, static_cast<GLsizeiptr>(bytes), MAP_FLAGS));
        if (slot.mapped == nullptr) {
            slot.buffer = gl::Buffer{gl::NoCreate};
            slot.capacity = 0;
            throw GlError("cannot map a " + std::to_string(bytes) +
                          "-byte pixel-buffer object for read-back");
        }
        slot.capacity = bytes;
    }

    glBindFramebuffer(GL_READ_FRAMEBUFFER, target.framebuffer().id());
    glNamedFramebufferReadBuffer(target.framebuffer().id(),
                                 GL_COLOR_ATTACHMENT0 + static_cast<GLenum>(attachment));
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    glPixelStorei(GL_PACK_ROW_LENGTH, 0);
    glPixelStorei(GL_PACK_SKIP_ROWS, 0);
    glPixelStorei(GL_PACK_SKIP_PIXELS, 0);
    glBindBuffer(GL_PIXEL_PACK_BUFFER, slot.buffer.id());
    glReadPixels(0, 0, size.width, size.height, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
    glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
    slot.fence = glFenceSync(GL_SYNC_GPU_COMMANDS_COMPLETE, 0);
    glFlush(); // start the copy now, not at the first wait

    slot.state = Slot::State::Pending;
    slot.serial = mNextSerial++;
    slot.width = size.width;
    slot.height = size.height;
    return {static_cast<std::size_t>(free - mSlots.begin()), slot.serial};
}

ImageView PixelReadback::wait(Ticket ticket, std::chrono::nanoseconds timeout) {
    MARION_ASSERT(ticket.slot < mSlots.size() && mSlots[ticket.slot].serial == ticket.serial,
                  "PixelReadback::wait(): stale or foreign ticket");
    Slot& slot = mSlots[ticket.slot];
    if (slot.state == Slot::State::Pending) {
        const GLenum result = glClientWaitSync(slot.fence, GL_SYNC_FLUSH_COMMANDS_BIT,
                                               static_cast<GLuint64>(timeout.count()));
        if (result == GL_TIMEOUT_EXPIRED || result == GL_WAIT_FAILED) {
            throw GlError(result == GL_TIMEOUT_EXPIRED
                              ? "read-back did not finish within the time allowed"
                              : "waiting for the read-back fence failed");
        }
        glDeleteSync(slot.fence);
        slot.fence = nullptr;
        slot.state = Slot::State::Ready;
    }
    MARION_ASSERT(slot.state == Slot::State::Ready, "PixelReadback::wait(): slot not started");
    return ImageView{slot.mapped, slot.width,         slot.height,
                     slot.stride, PixelFormat::RGBA8, RowOrder::BottomUp};
}

void PixelReadback::release(Ticket ticket) noexcept {
    MARION_ASSERT(ticket.slot < mSlots.size() && mSlots[ticket.slot].serial == ticket.serial,
                  "PixelReadback::release(): stale or foreign ticket");
    Slot& slot = mSlots[ticket.slot];
    if (slot.fence != nullptr) {
        glDeleteSync(slot.fence);
        slot.fence = nullptr;
    }
    slot.state = Slot::State::Free;
}

bool PixelReadback::hasFreeSlot() const noexcept {
    return std::any_of(mSlots.begin(), mSlots.end(),
                       [](const Slot& slot) { return slot.state == Slot::State::Free; });
}

bool PixelReadback::idle() const noexcept {
    return std::all_of(mSlots.begin(), mSlots.end(),
                       [](const Slot& slot) { return slot.state == Slot::State::Free; });
}

std::size_t PixelReadback::slotCount() const noexcept {
    return mSlots.size();
}

Image readColour(const RenderTarget& target, std::size_t attachment) {
    PixelReadback readback(1);
    const auto ticket = readback.start(target, attachment);
    Image image = Image::copyOf(readback.wait(ticket));
    readback.release(ticket);
    return image;
}

} // namespace marion
