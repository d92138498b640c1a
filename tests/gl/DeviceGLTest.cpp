#include "GlTest.h"

#include <marion/core/Error.h>
#include <marion/gl/Device.h>
#include <marion/gl/OpenGL.h>

#include <gtest/gtest.h>

namespace marion {
namespace {

TEST(DeviceGLTest, EnumerationFindsAUsableDevice) {
    const auto devices = enumerateDevices();
    ASSERT_FALSE(devices.empty());
    bool usable = false;
    for (const DeviceInfo& device : devices) {
        EXPECT_EQ(device.index, &device - devices.data());
        if (device.probeError.empty()) {
            usable = true;
            EXPECT_FALSE(device.renderer.empty());
            EXPECT_FALSE(device.glVersion.empty());
            EXPECT_FALSE(device.driver.empty());
            EXPECT_FALSE(device.eglVendor.empty());
        }
        std::cout << "  device " << device.describe() << "\n";
    }
    EXPECT_TRUE(usable) << "no device could make a GL context";
}

TEST(DeviceGLTest, EnumerationLeavesTheCurrentContextAlone) {
    Context context;
    (void)enumerateDevices();
    EXPECT_EQ(Context::current(), &context);
    // Still usable: the probe contexts were unbound and the original rebound.
    GLint major = 0;
    glGetIntegerv(GL_MAJOR_VERSION, &major);
    EXPECT_GE(major, 4);
}

TEST(DeviceGLTest, ContextOnTheDefaultDeviceMeetsTheVersionFloor) {
    Context context;
    EXPECT_TRUE(context.version().atLeast(4, 3));
    if (!context.version().atLeast(4, 5)) {
        EXPECT_TRUE(context.hasExtension("GL_ARB_direct_state_access"));
        EXPECT_TRUE(context.hasExtension("GL_ARB_buffer_storage"));
    }
    EXPECT_EQ(context.ownerThread(), std::this_thread::get_id());
    GLint mask = 0;
    glGetIntegerv(GL_CONTEXT_PROFILE_MASK, &mask);
    EXPECT_NE(mask & GL_CONTEXT_CORE_PROFILE_BIT, 0);
    EXPECT_FALSE(context.device().renderer.empty());
}

TEST(DeviceGLTest, MissingDeviceIsATypedError) {
    const auto devices = enumerateDevices(false);
    try {
        Context context({.device = static_cast<int>(devices.size()) + 3, .debug = false});
        ADD_FAILURE() << "made a context on a device that does not exist";
    } catch (const DeviceError& error) {
        EXPECT_NE(std::string(error.what()).find("no device"), std::string::npos) << error.what();
    }
    EXPECT_EQ(Context::current(), nullptr);
}

TEST(DeviceGLTest, DebugContextRoutesMessages) {
    Context context({.device = std::nullopt, .debug = true});
    EXPECT_TRUE(context.debugOutput());
    GLint flags = 0;
    glGetIntegerv(GL_CONTEXT_FLAGS, &flags);
    EXPECT_NE(static_cast<GLuint>(flags) & GL_CONTEXT_FLAG_DEBUG_BIT, 0u);
    // An application message travels through the callback without crashing.
    glDebugMessageInsert(GL_DEBUG_SOURCE_APPLICATION, GL_DEBUG_TYPE_MARKER, 1,
                         GL_DEBUG_SEVERITY_NOTIFICATION, -1, "marion debug test");
    EXPECT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));
}

} // namespace
} // namespace marion
