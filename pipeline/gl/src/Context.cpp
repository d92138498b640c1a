#include "Egl.h"

#include <marion/core/Assert.h>
#include <marion/core/Error.h>
#include <marion/gl/Context.h>
#include <marion/gl/OpenGL.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>

namespace marion {
namespace {

thread_local Context* tCurrent = nullptr;

bool debugByDefault() {
    if (const char* value = std::getenv("MARION_GL_DEBUG"); value != nullptr && *value != '\0') {
        return std::strcmp(value, "0") != 0;
    }
#ifdef NDEBUG
    return false;
#else
    return true;
#endif
}

const char* debugSourceName(GLenum source) {
    switch (source) {
    case GL_DEBUG_SOURCE_API:
        return "api";
    case GL_DEBUG_SOURCE_WINDOW_SYSTEM:
        return "window-system";
    case GL_DEBUG_SOURCE_SHADER_COMPILER:
        return "shader-compiler";
    case GL_DEBUG_SOURCE_THIRD_PARTY:
        return "third-party";
    case GL_DEBUG_SOURCE_APPLICATION:
        return "application";
    default:
        return "other";
    }
}

const char* debugTypeName(GLenum type) {
    switch (type) {
    case GL_DEBUG_TYPE_ERROR:
        return "error";
    case GL_DEBUG_TYPE_DEPRECATED_BEHAVIOR:
        return "deprecated";
    case GL_DEBUG_TYPE_UNDEFINED_BEHAVIOR:
        return "undefined-behaviour";
    case GL_DEBUG_TYPE_PORTABILITY:
        return "portability";
    case GL_DEBUG_TYPE_PERFORMANCE:
        return "performance";
    case GL_DEBUG_TYPE_MARKER:
        return "marker";
    default:
        return "other";
    }
}

// KHR_debug messages to the log, at a level that follows their severity.
void APIENTRY onDebugMessage(GLenum source, GLenum type, GLuint id, GLenum severity, GLsizei length,
                             const GLchar* message, const void* user) {
    const int device = *static_cast<const int*>(user);
    const std::string_view text(message, length >= 0 ? static_cast<std::size_t>(length)
                                                     : std::strlen(message));
    spdlog::level::level_enum level = spdlog::level::trace;
    switch (severity) {
    case GL_DEBUG_SEVERITY_HIGH:
        level = spdlog::level::err;
        break;
    case GL_DEBUG_SEVERITY_MEDIUM:
        level = spdlog::level::warn;
        break;
    case GL_DEBUG_SEVERITY_LOW:
        level = spdlog::level::debug;
        break;
    default:
        break;
    }
    spdlog::log(level, "GL[device {}] {} {} #{}: {}", device, debugSourceName(source),
                debugTypeName(type), id, text);
}

} // namespace

struct Context::State {
    DeviceInfo device;
    egl::RawContext raw;
    bool debug = false;
    std::thread::id owner;
    bool lost = false;
    std::vector<std::string> extensions; // sorted
};

Context::Context(const ContextOptions& options)
    : mState(std::make_unique<State>()) {
    MARION_ASSERT(tCurrent == nullptr,
                  "Context::Context(): this thread already owns a Marion context; one per thread");
    State& state = *mState;
    auto devices = enumerateDevices(false);
    const int index = options.device.value_or(defaultDeviceIndex(devices));
    if (index < 0 || static_cast<std::size_t>(index) >= devices.size()) {
        throw DeviceError("there is no device " + std::to_string(index) + "; this machine has " +
                          std::to_string(devices.size()) + " (see marion-server --list-devices)");
    }
    state.device = devices[static_cast<std::size_t>(index)];
    state.debug = options.debug.value_or(debugByDefault());
    state.owner = std::this_thread::get_id();

    egl::Display& display = egl::acquireDisplay(index);
    state.device.eglVendor = display.vendor();
    state.raw = egl::createContext(display, state.debug, "device " + std::to_string(index));

    egl::readGlStrings(state.device);

    GLint count = 0;
    glGetIntegerv(GL_NUM_EXTENSIONS, &count);
    state.extensions.reserve(static_cast<std::size_t>(count));
    for (GLint i = 0; i < count; ++i) {
        const auto* name =
            reinterpret_cast<const char*>(glGetStringi(GL_EXTENSIONS, static_cast<GLuint>(i)));
        if (name != nullptr) {
            state.extensions.emplace_back(name);
        }
    }
    std::sort(state.extensions.begin(), state.extensions.end());

    if (state.debug) {
        GLint flags = 0;
        glGetIntegerv(GL_CONTEXT_FLAGS, &flags);
        if ((static_cast<GLuint>(flags) & GL_CONTEXT_FLAG_DEBUG_BIT) != 0) {
            glEnable(GL_DEBUG_OUTPUT);
            glEnable(GL_DEBUG_OUTPUT_SYNCHRONOUS);
            glDebugMessageCallback(onDebugMessage, &state.device.index);
        } else {
            spdlog::warn("device {}: KHR_debug output asked for but the driver made no debug "
                         "context",
                         index);
            state.debug = false;
        }
    }
    tCurrent = this;
    spdlog::debug("context on device {} ({}), OpenGL {}.{}{}", index, state.device.renderer,
                  state.raw.version.major, state.raw.version.minor,
                  state.debug ? ", KHR_debug on" : "");
}

Context::~Context() {
    MARION_ASSERT(std::this_thread::get_id() == mState->owner,
                  "Context::~Context(): a context must be destroyed on the thread that owns it");
    if (mState->debug) {
        glDebugMessageCallback(nullptr, nullptr);
    }
    egl::destroyContext(mState->raw);
    // Frees EGL's per-thread state; the next context on this thread rebinds its API.
    eglReleaseThread();
    tCurrent = nullptr;
}

Context* Context::current() noexcept {
    return tCurrent;
}

const DeviceInfo& Context::device() const noexcept {
    return mState->device;
}

GlVersion Context::version() const noexcept {
    return mState->raw.version;
}

bool Context::debugOutput() const noexcept {
    return mState->debug;
}

bool Context::hasExtension(std::string_view name) const {
    return std::binary_search(mState->extensions.begin(), mState->extensions.end(), name);
}

bool Context::resetNotification() const noexcept {
    return mState->raw.resetNotification;
}

bool Context::lost() {
    MARION_ASSERT(std::this_thread::get_id() == mState->owner,
                  "Context::lost(): ask on the thread that owns the context");
    if (!mState->lost && mState->raw.resetNotification) {
        const GLenum status = glGetGraphicsResetStatus();
        if (status != GL_NO_ERROR) {
            spdlog::error("device {}: the OpenGL context was lost to a GPU reset ({})",
                          mState->device.index,
                          status == GL_GUILTY_CONTEXT_RESET     ? "caused by this context"
                          : status == GL_INNOCENT_CONTEXT_RESET ? "caused by another context"
                                                                : "cause unknown");
            mState->lost = true;
        }
    }
    return mState->lost;
}

void Context::markLost() noexcept {
    mState->lost = true;
}

std::thread::id Context::ownerThread() const noexcept {
    return mState->owner;
}

} // namespace marion
