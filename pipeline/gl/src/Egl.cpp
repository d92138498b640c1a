#include "Egl.h"

#include <marion/core/Error.h>
#include <marion/gl/OpenGL.h>

#include <spdlog/spdlog.h>

#include <cstring>
#include <map>
#include <mutex>

namespace marion::egl {

const char* errorName(EGLint error) noexcept {
    switch (error) {
    case EGL_SUCCESS:
        return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED:
        return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS:
        return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC:
        return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE:
        return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONTEXT:
        return "EGL_BAD_CONTEXT";
    case EGL_BAD_CONFIG:
        return "EGL_BAD_CONFIG";
    case EGL_BAD_CURRENT_SURFACE:
        return "EGL_BAD_CURRENT_SURFACE";
    case EGL_BAD_DISPLAY:
        return "EGL_BAD_DISPLAY";
    case EGL_BAD_SURFACE:
        return "EGL_BAD_SURFACE";
    case EGL_BAD_MATCH:
        return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER:
        return "EGL_BAD_PARAMETER";
    case EGL_BAD_NATIVE_PIXMAP:
        return "EGL_BAD_NATIVE_PIXMAP";
    case EGL_BAD_NATIVE_WINDOW:
        return "EGL_BAD_NATIVE_WINDOW";
    case EGL_CONTEXT_LOST:
        return "EGL_CONTEXT_LOST";
    default:
        return "unknown EGL error";
    }
}

std::string lastError() {
    return errorName(eglGetError());
}

bool hasExtension(const char* list, std::string_view name) noexcept {
    if (list == nullptr) {
        return false;
    }
    const std::string_view all(list);
    for (std::size_t start = 0; start < all.size();) {
        const std::size_t end = std::min(all.find(' ', start), all.size());
        if (all.substr(start, end - start) == name) {
            return true;
        }
        start = end + 1;
    }
    return false;
}

bool hasClientExtension(std::string_view name) noexcept {
    // EGL_EXT_client_extensions: queried on EGL_NO_DISPLAY; NULL without it.
    return hasExtension(eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS), name);
}

namespace {

struct DeviceApi {
    PFNEGLQUERYDEVICESEXTPROC queryDevices = nullptr;
    PFNEGLQUERYDEVICESTRINGEXTPROC queryDeviceString = nullptr;
};

// Extension entry points: glvnd's libEGL exports only core EGL, so these come
// from eglGetProcAddress (which is allowed before any display exists).
const DeviceApi& deviceApi() {
    static const DeviceApi api = [] {
        DeviceApi loaded;
        if (hasClientExtension("EGL_EXT_device_enumeration") ||
            hasClientExtension("EGL_EXT_device_base")) {
            loaded.queryDevices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(
                eglGetProcAddress("eglQueryDevicesEXT"));
        }
        if (hasClientExtension("EGL_EXT_device_query") ||
            hasClientExtension("EGL_EXT_device_base")) {
            loaded.queryDeviceString = reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(
                eglGetProcAddress("eglQueryDeviceStringEXT"));
        }
        return loaded;
    }();
    return api;
}

} // namespace

const std::vector<EGLDeviceEXT>& devices() {
    static const std::vector<EGLDeviceEXT> list = [] {
        std::vector<EGLDeviceEXT> found;
        const DeviceApi& api = deviceApi();
        if (api.queryDevices == nullptr || !hasClientExtension("EGL_EXT_platform_device")) {
            spdlog::info("EGL has no device enumeration (EGL_EXT_device_enumeration + "
                         "EGL_EXT_platform_device); using the default display");
            return found;
        }
        EGLint count = 0;
        if (api.queryDevices(0, nullptr, &count) != EGL_TRUE || count <= 0) {
            spdlog::warn("eglQueryDevicesEXT found no devices ({}); using the default display",
                         lastError());
            return found;
        }
        found.resize(static_cast<std::size_t>(count));
        if (api.queryDevices(count, found.data(), &count) != EGL_TRUE) {
            spdlog::warn("eglQueryDevicesEXT failed ({}); using the default display", lastError());
            found.clear();
            return found;
        }
        found.resize(static_cast<std::size_t>(count));
        return found;
    }();
    return list;
}

std::string deviceString(EGLDeviceEXT device, EGLint name) {
    const DeviceApi& api = deviceApi();
    if (api.queryDeviceString == nullptr) {
        return {};
    }
    const char* value = api.queryDeviceString(device, name);
    if (value == nullptr) {
        (void)eglGetError(); // an unsupported name is not an error worth keeping
        return {};
    }
    return value;
}

Display::Display(EGLDisplay handle, int deviceIndex, bool viaPlatformDevice)
    : mHandle(handle)
    , mDeviceIndex(deviceIndex)
    , mViaPlatformDevice(viaPlatformDevice) {
    EGLint major = 0;
    EGLint minor = 0;
    if (eglInitialize(mHandle, &major, &minor) != EGL_TRUE) {
        throw DeviceError("cannot initialise the EGL display of device " +
                          std::to_string(deviceIndex) + ": eglInitialize failed with " +
                          lastError());
    }
    mMajor = major;
    mMinor = minor;
    const char* extensions = eglQueryString(mHandle, EGL_EXTENSIONS);
    mExtensions = extensions != nullptr ? extensions : "";
    const char* vendor = eglQueryString(mHandle, EGL_VENDOR);
    mVendor = vendor != nullptr ? vendor : "unknown";
}

bool Display::hasExtension(std::string_view name) const noexcept {
    return egl::hasExtension(mExtensions.c_str(), name);
}

namespace {

// One display per device for the life of the process; the registry itself
// is never destroyed, so no display is terminated during static destruction.
struct DisplayRegistry {
    std::mutex mutex;
    std::map<int, std::unique_ptr<Display>> displays;
};

DisplayRegistry& registry() {
    static auto* instance = new DisplayRegistry; // NOLINT: deliberately immortal
    return *instance;
}

EGLDisplay openDisplayHandle(int index, bool& viaPlatformDevice) {
    const auto& list = devices();
    if (!list.empty()) {
        if (index < 0 || static_cast<std::size_t>(index) >= list.size()) {
            throw DeviceError("there is no EGL device " + std::to_string(index) +
                              "; this machine has " + std::to_string(list.size()) +
                              " (see marion-server --list-devices)");
        }
        viaPlatformDevice = true;
        EGLDisplay display = eglGetPlatformDisplay(EGL_PLATFORM_DEVICE_EXT,
                                                   list[static_cast<std::size_t>(index)], nullptr);
        if (display == EGL_NO_DISPLAY) {
            throw DeviceError("eglGetPlatformDisplay(EGL_PLATFORM_DEVICE_EXT) failed for device " +
                              std::to_string(index) + " with " + lastError());
        }
        return display;
    }
    if (index != 0) {
        throw DeviceError("there is no EGL device " + std::to_string(index) +
                          "; without device enumeration only the default display (0) exists");
    }
    viaPlatformDevice = false;
    EGLDisplay display = EGL_NO_DISPLAY;
    if (hasClientExtension("EGL_MESA_platform_surfaceless")) {
        display =
            eglGetPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    }
    if (display == EGL_NO_DISPLAY) {
        display = eglGetDisplay(EGL_DEFAULT_DISPLAY);
    }
    if (display == EGL_NO_DISPLAY) {
        throw DeviceError("EGL offers no display at all: no device enumeration, no surfaceless "
                          "platform and no default display (" +
                          lastError() + ")");
    }
    return display;
}

} // namespace

Display& acquireDisplay(int index) {
    DisplayRegistry& reg = registry();
    const std::lock_guard lock(reg.mutex);
    auto it = reg.displays.find(index);
    if (it == reg.displays.end()) {
        bool viaPlatformDevice = false;
        EGLDisplay handle = openDisplayHandle(index, viaPlatformDevice);
        it =
            reg.displays.emplace(index, std::make_unique<Display>(handle, index, viaPlatformDevice))
                .first;
    }
    return *it->second;
}

namespace {

struct Attempt {
    int major;
    int minor;
};

// Whether the display can be asked for a context that reports a GPU reset
// (EGL 1.5 core, or EGL_EXT_create_context_robustness before it).
bool offersResetNotification(const Display& display) {
    return display.major() > 1 || display.minor() >= 5 ||
           display.hasExtension("EGL_EXT_create_context_robustness");
}

std::vector<EGLint> contextAttributes(const Display& display, Attempt version, bool debug,
                                      bool resetNotification) {
    std::vector<EGLint> attributes{
        EGL_CONTEXT_MAJOR_VERSION,       version.major,
        EGL_CONTEXT_MINOR_VERSION,       version.minor,
        EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT};
    if (resetNotification) {
        // A reset (driver recovery from a hung or faulted GPU) makes the
        // context lost instead of undefined, and glGetGraphicsResetStatus
        // says so, so a worker can rebuild itself.
        if (display.major() > 1 || display.minor() >= 5) {
            attributes.insert(attributes.end(), {EGL_CONTEXT_OPENGL_RESET_NOTIFICATION_STRATEGY,
                                                 EGL_LOSE_CONTEXT_ON_RESET});
        } else {
            attributes.insert(attributes.end(), {EGL_CONTEXT_OPENGL_RESET_NOTIFICATION_STRATEGY_EXT,
                                                 EGL_LOSE_CONTEXT_ON_RESET_EXT});
        }
    }
    if (debug) {
        if (display.major() > 1 || display.minor() >= 5) {
            attributes.insert(attributes.end(), {EGL_CONTEXT_OPENGL_DEBUG, EGL_TRUE});
        } else {
            attributes.insert(attributes.end(),
                              {EGL_CONTEXT_FLAGS_KHR, EGL_CONTEXT_OPENGL_DEBUG_BIT_KHR});
        }
    }
    attributes.push_back(EGL_NONE);
    return attributes;
}

bool glHasExtension(std::string_view name) {
    GLint count = 0;
    glGetIntegerv(GL_NUM_EXTENSIONS, &count);
    for (GLint i = 0; i < count; ++i) {
        const auto* value =
            reinterpret_cast<const char*>(glGetStringi(GL_EXTENSIONS, static_cast<GLuint>(i)));
        if (value != nullptr && name == value) {
            return true;
        }
    }
    return false;
}

// What the driver offers when asked for nothing in particular, for the error.
std::string offeredVersion(const Display& display, EGLConfig config, EGLSurface surface) {
    const EGLint none[] = {EGL_NONE};
    EGLContext fallback = eglCreateContext(display.handle(), config, EGL_NO_CONTEXT, none);
    if (fallback == EGL_NO_CONTEXT) {
        return "no OpenGL context at all (" + lastError() + ")";
    }
    std::string offered = "unknown";
    if (eglMakeCurrent(display.handle(), surface, surface, fallback) == EGL_TRUE) {
        const auto* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
        const auto* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
        offered = std::string("OpenGL ") + (version != nullptr ? version : "?") + " on " +
                  (renderer != nullptr ? renderer : "?");
        eglMakeCurrent(display.handle(), EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }
    eglDestroyContext(display.handle(), fallback);
    return offered;
}

} // namespace

RawContext createContext(Display& display, bool debug, const std::string& deviceName) {
    if (eglBindAPI(EGL_OPENGL_API) != EGL_TRUE) {
        throw DeviceError(
            deviceName +
            " does not support desktop OpenGL through EGL (eglBindAPI: " + lastError() + ")");
    }
    const bool surfaceless = display.hasExtension("EGL_KHR_surfaceless_context");
    EGLConfig config = EGL_NO_CONFIG_KHR;
    if (!surfaceless || !display.hasExtension("EGL_KHR_no_config_context")) {
        const EGLint wanted[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE,
                                 surfaceless ? 0 : EGL_PBUFFER_BIT, EGL_NONE};
        EGLint count = 0;
        if (eglChooseConfig(display.handle(), wanted, &config, 1, &count) != EGL_TRUE ||
            count < 1) {
            throw DeviceError(deviceName + " has no EGL config for OpenGL rendering" +
                              (surfaceless ? std::string() : " to a pbuffer") + " (" + lastError() +
                              ")");
        }
    }

    RawContext raw;
    raw.display = &display;
    if (!surfaceless) {
        const EGLint size[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
        raw.surface = eglCreatePbufferSurface(display.handle(), config, size);
        if (raw.surface == EGL_NO_SURFACE) {
            throw DeviceError(deviceName + " cannot make a 1x1 pbuffer and is not surfaceless (" +
                              lastError() + ")");
        }
    }

    std::string tried;
    const bool robust = offersResetNotification(display);
    for (const Attempt attempt : {Attempt{4, 5}, Attempt{4, 3}}) {
        // With reset notification where offered; a driver that refuses it
        // gets the same version without.
        for (const bool notify : {robust, false}) {
            const auto attributes = contextAttributes(display, attempt, debug, notify);
            raw.context =
                eglCreateContext(display.handle(), config, EGL_NO_CONTEXT, attributes.data());
            if (raw.context != EGL_NO_CONTEXT || !notify) {
                break;
            }
        }
        if (raw.context != EGL_NO_CONTEXT) {
            break;
        }
        tried += " " + std::to_string(attempt.major) + "." + std::to_string(attempt.minor) +
                 " core: " + lastError() + ";";
    }
    if (raw.context == EGL_NO_CONTEXT) {
        const std::string offered = offeredVersion(display, config, raw.surface);
        if (raw.surface != EGL_NO_SURFACE) {
            eglDestroySurface(display.handle(), raw.surface);
        }
        throw DeviceError(deviceName +
                          ": Marion needs OpenGL 4.5 core (or 4.3 core with "
                          "GL_ARB_direct_state_access and GL_ARB_buffer_storage); tried" +
                          tried + " the driver offers " + offered);
    }
    if (eglMakeCurrent(display.handle(), raw.surface, raw.surface, raw.context) != EGL_TRUE) {
        const std::string error = lastError();
        destroyContext(raw);
        throw DeviceError(deviceName + ": eglMakeCurrent failed with " + error);
    }

    GLint major = 0;
    GLint minor = 0;
    glGetIntegerv(GL_MAJOR_VERSION, &major);
    glGetIntegerv(GL_MINOR_VERSION, &minor);
    raw.version = {major, minor};
    if (raw.version.atLeast(4, 5) || glHasExtension("GL_KHR_robustness") ||
        glHasExtension("GL_ARB_robustness")) {
        GLint strategy = GL_NO_RESET_NOTIFICATION;
        glGetIntegerv(GL_RESET_NOTIFICATION_STRATEGY, &strategy);
        raw.resetNotification = strategy == GL_LOSE_CONTEXT_ON_RESET;
    }
    if (!raw.version.atLeast(4, 5)) {
        std::string missing;
        for (const char* name : {"GL_ARB_direct_state_access", "GL_ARB_buffer_storage"}) {
            if (!glHasExtension(name)) {
                missing += std::string(missing.empty() ? "" : ", ") + name;
            }
        }
        if (!missing.empty()) {
            const auto* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
            destroyContext(raw);
            throw DeviceError(deviceName + ": the driver offers OpenGL " +
                              (version != nullptr ? version : "?") + " without " + missing +
                              ", which Marion needs below OpenGL 4.5");
        }
    }
    return raw;
}

void destroyContext(RawContext& raw) noexcept {
    if (raw.display == nullptr) {
        return;
    }
    EGLDisplay display = raw.display->handle();
    if (eglGetCurrentContext() == raw.context) {
        eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }
    if (raw.context != EGL_NO_CONTEXT) {
        eglDestroyContext(display, raw.context);
    }
    if (raw.surface != EGL_NO_SURFACE) {
        eglDestroySurface(display, raw.surface);
    }
    raw.context = EGL_NO_CONTEXT;
    raw.surface = EGL_NO_SURFACE;
    raw.display = nullptr;
}

CurrentBindingGuard::CurrentBindingGuard() noexcept
    : mApi(eglQueryAPI())
    , mDisplay(eglGetCurrentDisplay())
    , mContext(eglGetCurrentContext())
    , mDraw(eglGetCurrentSurface(EGL_DRAW))
    , mRead(eglGetCurrentSurface(EGL_READ)) {}

CurrentBindingGuard::~CurrentBindingGuard() {
    eglBindAPI(mApi);
    if (mContext != EGL_NO_CONTEXT) {
        eglMakeCurrent(mDisplay, mDraw, mRead, mContext);
    }
}

} // namespace marion::egl
