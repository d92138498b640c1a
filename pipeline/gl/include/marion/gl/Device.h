#pragma once
// Rendering devices as EGL sees them (EGL_EXT_device_enumeration). Through
// glvnd this lists the devices of every installed vendor: NVIDIA GPUs through
// the NVIDIA EGL vendor library, Mesa's DRM devices and its software
// rasteriser. Nothing here prefers one vendor by name.

#include <marion/core/Export.h>

#include <optional>
#include <string>
#include <vector>

namespace marion {

// What one device is, read from EGL device strings and from a short-lived GL
// context on it.
struct DeviceInfo {
    int index = 0;                 // position in the EGL device list; stable for one process
    std::string eglVendor;         // EGL_VENDOR of its display, e.g. "NVIDIA", "Mesa Project"
    std::string glVendor;          // GL_VENDOR
    std::string renderer;          // GL_RENDERER, e.g. "NVIDIA H100 PCIe/PCIe/SSE2"
    std::string driver;            // driver name and version, from GL_VERSION
    std::string glVersion;         // GL_VERSION as the driver reports it
    std::string drmPath;           // EGL_DRM_DEVICE_FILE_EXT, or empty
    std::string renderNode;        // EGL_DRM_RENDER_NODE_FILE_EXT, or empty
    bool software = false;         // EGL_MESA_device_software: a CPU rasteriser
    bool viaPlatformDevice = true; // false when no device enumeration was available
    std::string probeError;        // why a GL context could not be made on it, or empty

    // One line for logs and --list-devices.
    [[nodiscard]] MARION_EXPORT std::string describe() const;
};

// Lists the devices; with queryRenderer, opens a short GL context on each to
// read renderer, vendor and driver (the calling thread's current context is
// restored). Never empty: when EGL has no device enumeration, the one entry
// describes the default (surfaceless or EGL_DEFAULT_DISPLAY) display.
// Throws DeviceError when EGL offers no display at all.
[[nodiscard]] MARION_EXPORT std::vector<DeviceInfo> enumerateDevices(bool queryRenderer = true);

// Index of the device a context gets when none is asked for: MARION_DEVICE if
// set, else the first hardware device, else the first device.
// Throws ConfigError when MARION_DEVICE is not a valid index.
[[nodiscard]] MARION_EXPORT int defaultDeviceIndex(const std::vector<DeviceInfo>& devices);

// Parses a device selection ("all", or comma-separated indices such as
// "0,2") against the device list. "all" means every hardware device, or every
// device when there is no hardware one. Throws ConfigError naming the
// offending entry.
[[nodiscard]] MARION_EXPORT std::vector<int>
parseDeviceSelection(const std::string& selection, const std::vector<DeviceInfo>& devices);

} // namespace marion
