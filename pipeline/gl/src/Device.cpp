#include "Egl.h"

#include <marion/core/Error.h>
#include <marion/gl/Device.h>
#include <marion/gl/OpenGL.h>

#include <algorithm>
#include <charconv>
#include <cstdlib>
#include <sstream>

namespace marion {
namespace {

std::string glString(GLenum name) {
    const auto* value = reinterpret_cast<const char*>(glGetString(name));
    return value != nullptr ? value : "";
}

// "4.5 (Core Profile) Mesa 22.3.6" -> "Mesa 22.3.6"; "4.6.0 NVIDIA 550.54" -> "NVIDIA 550.54".
std::string driverFromVersion(const std::string& version) {
    std::string rest = version.substr(std::min(version.find(' '), version.size()));
    for (const std::string_view noise : {" (Core Profile)", " (Compatibility Profile)"}) {
        if (rest.starts_with(noise)) {
            rest.erase(0, noise.size());
        }
    }
    const auto first = rest.find_first_not_of(' ');
    return first == std::string::npos ? version : rest.substr(first);
}

} // namespace

void egl::readGlStrings(DeviceInfo& info) {
    info.glVendor = glString(GL_VENDOR);
    info.renderer = glString(GL_RENDERER);
    info.glVersion = glString(GL_VERSION);
    info.driver = driverFromVersion(info.glVersion);
}

namespace {

void probeRenderer(DeviceInfo& info) {
    const egl::CurrentBindingGuard restore;
    try {
        egl::Display& display = egl::acquireDisplay(info.index);
        info.eglVendor = display.vendor();
        egl::RawContext raw =
            egl::createContext(display, false, "device " + std::to_string(info.index));
        egl::readGlStrings(info);
        egl::destroyContext(raw);
    } catch (const Error& error) {
        info.probeError = error.what();
    }
}

} // namespace

std::string DeviceInfo::describe() const {
    std::ostringstream out;
    out << index << ": " << (renderer.empty() ? "(renderer unknown)" : renderer);
    out << " | vendor " << (glVendor.empty() ? eglVendor : glVendor);
    if (!eglVendor.empty()) {
        out << " (EGL: " << eglVendor << ")";
    }
    if (!driver.empty()) {
        out << " | driver " << driver;
    }
    out << " | drm " << (drmPath.empty() ? "none" : drmPath);
    if (!renderNode.empty()) {
        out << " (render node " << renderNode << ")";
    }
    out << (software ? " | software" : " | hardware");
    if (!viaPlatformDevice) {
        out << " | default display";
    }
    if (!probeError.empty()) {
        out << " | unusable: " << probeError;
    }
    return out.str();
}

std::vector<DeviceInfo> enumerateDevices(bool queryRenderer) {
    std::vector<DeviceInfo> result;
    const auto& devices = egl::devices();
    if (devices.empty()) {
        DeviceInfo info;
        info.viaPlatformDevice = false;
        result.push_back(std::move(info));
    }
    for (std::size_t i = 0; i < devices.size(); ++i) {
        DeviceInfo info;
        info.index = static_cast<int>(i);
        const std::string extensions = egl::deviceString(devices[i], EGL_EXTENSIONS);
        info.software = egl::hasExtension(extensions.c_str(), "EGL_MESA_device_software");
        if (egl::hasExtension(extensions.c_str(), "EGL_EXT_device_drm")) {
            info.drmPath = egl::deviceString(devices[i], EGL_DRM_DEVICE_FILE_EXT);
        }
        if (egl::hasExtension(extensions.c_str(), "EGL_EXT_device_drm_render_node")) {
            info.renderNode = egl::deviceString(devices[i], EGL_DRM_RENDER_NODE_FILE_EXT);
        }
        result.push_back(std::move(info));
    }
    if (queryRenderer) {
        for (DeviceInfo& info : result) {
            probeRenderer(info);
        }
    }
    return result;
}

int defaultDeviceIndex(const std::vector<DeviceInfo>& devices) {
    if (devices.empty()) {
        throw DeviceError("no rendering device: EGL lists none");
    }
    if (const char* chosen = std::getenv("MARION_DEVICE"); chosen != nullptr && *chosen != '\0') {
        const auto selection = parseDeviceSelection(chosen, devices);
        if (selection.size() != 1) {
            throw ConfigError(std::string("MARION_DEVICE must name one device index, not \"") +
                              chosen + "\"");
        }
        return selection.front();
    }
    for (const DeviceInfo& info : devices) {
        if (!info.software) {
            return info.index;
        }
    }
    return devices.front().index;
}

std::vector<int> parseDeviceSelection(const std::string& selection,
                                      const std::vector<DeviceInfo>& devices) {
    std::vector<int> chosen;
    if (selection == "all") {
        for (const DeviceInfo& info : devices) {
            if (!info.software) {
                chosen.push_back(info.index);
            }
        }
        if (chosen.empty()) {
            for (const DeviceInfo& info : devices) {
                chosen.push_back(info.index);
            }
        }
        return chosen;
    }
    std::string_view rest(selection);
    while (true) {
        const std::size_t comma = rest.find(',');
        const std::string_view item = rest.substr(0, comma);
        int index = -1;
        const auto [end, ec] = std::from_chars(item.data(), item.data() + item.size(), index);
        if (item.empty() || ec != std::errc{} || end != item.data() + item.size()) {
            throw ConfigError("device selection \"" + selection + "\": \"" + std::string(item) +
                              "\" is not a device index (use \"all\" or indices like 0,1)");
        }
        if (index < 0 || static_cast<std::size_t>(index) >= devices.size()) {
            throw ConfigError("device selection \"" + selection + "\": there is no device " +
                              std::to_string(index) + "; this machine has " +
                              std::to_string(devices.size()));
        }
        if (std::find(chosen.begin(), chosen.end(), index) != chosen.end()) {
            throw ConfigError("device selection \"" + selection + "\" names device " +
                              std::to_string(index) + " twice");
        }
        chosen.push_back(index);
        if (comma == std::string_view::npos) {
            break;
        }
        rest.remove_prefix(comma + 1);
    }
    return chosen;
}

} // namespace marion
