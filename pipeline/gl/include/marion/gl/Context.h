#pragma once
// One OpenGL context on one EGL device, owned by one thread (paper §5.4.2:
// one context per worker thread). The constructor creates it and makes it
// current on the calling thread, which owns it from then on; GL objects made
// while it is current must be destroyed on that thread too.

#include <marion/core/Export.h>
#include <marion/gl/Device.h>

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <thread>

namespace marion {

struct ContextOptions {
    // Device index from enumerateDevices(); empty picks defaultDeviceIndex().
    std::optional<int> device;
    // KHR_debug output routed to the log; defaults to on in debug builds and
    // when MARION_GL_DEBUG=1.
    std::optional<bool> debug;
};

struct GlVersion {
    int major = 0;
    int minor = 0;
    [[nodiscard]] constexpr bool atLeast(int maj, int min) const noexcept {
        return major > maj || (major == maj && minor >= min);
    }
};

class MARION_EXPORT Context {
public:
    // Creates an OpenGL 4.5 core context (4.3 core with ARB_direct_state_access
    // and ARB_buffer_storage is accepted) on the chosen device and makes it
    // current on this thread. Throws DeviceError naming the device and what
    // its driver offered when no acceptable context can be made.
    explicit Context(const ContextOptions& options = {});
    // Must run on the owning thread; releases the context from it.
    ~Context();
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;
    Context(Context&&) = delete;
    Context& operator=(Context&&) = delete;

    // The Marion context current on the calling thread, or nullptr.
    [[nodiscard]] static Context* current() noexcept;

    // The device this context renders on.
    [[nodiscard]] const DeviceInfo& device() const noexcept;
    // The GL version actually created.
    [[nodiscard]] GlVersion version() const noexcept;
    // Whether KHR_debug output is routed to the log.
    [[nodiscard]] bool debugOutput() const noexcept;
    // Whether the driver lists the GL extension `name`.
    [[nodiscard]] bool hasExtension(std::string_view name) const;
    // Whether a GPU reset loses this context and says so (EGL reset
    // notification was granted); without it a reset goes unnoticed.
    [[nodiscard]] bool resetNotification() const noexcept;
    // Whether the context has been lost to a GPU reset (or markLost): every
    // GL call on it is then a no-op, and its owner must make a new one. Once
    // lost, always lost. Owning thread only.
    [[nodiscard]] bool lost();
    // Marks the context lost, as a reset would: for fault injection, which
    // cannot make a GPU reset on demand.
    void markLost() noexcept;
    // The thread that created and owns the context.
    [[nodiscard]] std::thread::id ownerThread() const noexcept;

private:
    struct State;
    std::unique_ptr<State> mState;
};

} // namespace marion
