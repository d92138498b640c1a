#pragma once
// EGL plumbing shared by device enumeration and contexts. Private to the
// pipeline library.

#include <marion/gl/Context.h>

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace marion::egl {

// Name of an EGL error code, e.g. "EGL_BAD_MATCH".
[[nodiscard]] const char* errorName(EGLint error) noexcept;
// The last EGL error on this thread, as a name.
[[nodiscard]] std::string lastError();
// Whether the space-separated extension list has `name`.
[[nodiscard]] bool hasExtension(const char* list, std::string_view name) noexcept;
[[nodiscard]] bool hasClientExtension(std::string_view name) noexcept;

// The EGL devices of this process, enumerated once. Empty when EGL has no
// device enumeration (then index 0 stands for the default display).
[[nodiscard]] const std::vector<EGLDeviceEXT>& devices();
// Device string query, or "" when unsupported.
[[nodiscard]] std::string deviceString(EGLDeviceEXT device, EGLint name);

// An initialised display, shared by every context on the same device. It is
// initialised on first use and never terminated: eglInitialize/eglTerminate
// are not reference counted, terminating a display another thread still
// renders on is undefined, and drivers unload at terminate (which also hides
// their allocations from LeakSanitizer's symboliser).
class Display {
public:
    Display(EGLDisplay handle, int deviceIndex, bool viaPlatformDevice);
    ~Display() = default;
    Display(const Display&) = delete;
    Display& operator=(const Display&) = delete;
    Display(Display&&) = delete;
    Display& operator=(Display&&) = delete;

    [[nodiscard]] EGLDisplay handle() const noexcept { return mHandle; }
    [[nodiscard]] int deviceIndex() const noexcept { return mDeviceIndex; }
    [[nodiscard]] bool viaPlatformDevice() const noexcept { return mViaPlatformDevice; }
    [[nodiscard]] bool hasExtension(std::string_view name) const noexcept;
    [[nodiscard]] const std::string& vendor() const noexcept { return mVendor; }
    [[nodiscard]] int major() const noexcept { return mMajor; }
    [[nodiscard]] int minor() const noexcept { return mMinor; }

private:
    EGLDisplay mHandle;
    int mDeviceIndex;
    bool mViaPlatformDevice;
    int mMajor = 0;
    int mMinor = 0;
    std::string mExtensions;
    std::string mVendor;
};

// The initialised display of device `index` (see devices()), alive for the
// rest of the process; throws DeviceError when the index is out of range or
// EGL refuses the display.
[[nodiscard]] Display& acquireDisplay(int index);

// A raw context made current on this thread, before it is wrapped in a
// marion::Context (also used for short probes during enumeration).
struct RawContext {
    Display* display = nullptr;
    EGLContext context = EGL_NO_CONTEXT;
    EGLSurface surface = EGL_NO_SURFACE; // a 1x1 pbuffer when not surfaceless
    GlVersion version;
    bool resetNotification = false; // a GPU reset loses the context and says so
};

// Creates an OpenGL 4.5 core context (4.3 core with DSA and buffer storage
// accepted) on `display` and makes it current on this thread. Throws
// DeviceError naming what the driver offered instead.
[[nodiscard]] RawContext createContext(Display& display, bool debug, const std::string& deviceName);
// Unbinds and destroys a raw context made by createContext on this thread.
void destroyContext(RawContext& raw) noexcept;

// Fills renderer, vendor, GL version and driver of `info` from the GL context
// current on this thread.
void readGlStrings(DeviceInfo& info);

// Saves the calling thread's current EGL binding and API; restores on destruction.
class CurrentBindingGuard {
public:
    CurrentBindingGuard() noexcept;
    ~CurrentBindingGuard();
    CurrentBindingGuard(const CurrentBindingGuard&) = delete;
    CurrentBindingGuard& operator=(const CurrentBindingGuard&) = delete;
    CurrentBindingGuard(CurrentBindingGuard&&) = delete;
    CurrentBindingGuard& operator=(CurrentBindingGuard&&) = delete;

private:
    EGLenum mApi;
    EGLDisplay mDisplay;
    EGLContext mContext;
    EGLSurface mDraw;
    EGLSurface mRead;
};

} // namespace marion::egl
