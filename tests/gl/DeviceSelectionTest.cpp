#include <marion/core/Error.h>
#include <marion/gl/Device.h>

#include <gtest/gtest.h>

#include <cstdlib>

namespace marion {
namespace {

std::vector<DeviceInfo> devices(std::initializer_list<bool> software) {
    std::vector<DeviceInfo> list;
    for (const bool isSoftware : software) {
        DeviceInfo info;
        info.index = static_cast<int>(list.size());
        info.software = isSoftware;
        list.push_back(info);
    }
    return list;
}

TEST(DeviceSelectionTest, AllMeansEveryHardwareDevice) {
    EXPECT_EQ(parseDeviceSelection("all", devices({false, true, false})), (std::vector<int>{0, 2}));
}

TEST(DeviceSelectionTest, AllFallsBackToSoftwareWhenThereIsNoHardware) {
    EXPECT_EQ(parseDeviceSelection("all", devices({true})), (std::vector<int>{0}));
}

TEST(DeviceSelectionTest, ListsOfIndices) {
    EXPECT_EQ(parseDeviceSelection("2,0", devices({false, false, false})),
              (std::vector<int>{2, 0}));
    EXPECT_EQ(parseDeviceSelection("1", devices({false, false})), (std::vector<int>{1}));
}

TEST(DeviceSelectionTest, BadSelectionsNameTheProblem) {
    const auto list = devices({false, false});
    for (const char* bad : {"", "2", "-1", "0,,1", "a", "0,0", "1.5", "0, 1"}) {
        try {
            (void)parseDeviceSelection(bad, list);
            ADD_FAILURE() << "accepted \"" << bad << "\"";
        } catch (const ConfigError& error) {
            EXPECT_NE(std::string(error.what()).find("device selection"), std::string::npos);
        }
    }
}

TEST(DeviceSelectionTest, DefaultPrefersHardware) {
    ::unsetenv("MARION_DEVICE");
    EXPECT_EQ(defaultDeviceIndex(devices({true, false})), 1);
    EXPECT_EQ(defaultDeviceIndex(devices({true})), 0);
}

TEST(DeviceSelectionTest, DefaultHonoursMarionDevice) {
    ::setenv("MARION_DEVICE", "0", 1);
    EXPECT_EQ(defaultDeviceIndex(devices({true, false})), 0);
    ::setenv("MARION_DEVICE", "7", 1);
    EXPECT_THROW((void)defaultDeviceIndex(devices({true, false})), ConfigError);
    ::setenv("MARION_DEVICE", "all", 1);
    EXPECT_THROW((void)defaultDeviceIndex(devices({false, false})), ConfigError);
    ::unsetenv("MARION_DEVICE");
}

TEST(DeviceSelectionTest, DescribeSaysWhatTheDeviceIs) {
    DeviceInfo info;
    info.index = 3;
    info.renderer = "NVIDIA H100";
    info.glVendor = "NVIDIA Corporation";
    info.eglVendor = "NVIDIA";
    info.driver = "NVIDIA 550.54";
    info.drmPath = "/dev/dri/card1";
    const std::string line = info.describe();
    for (const char* part : {"3:", "NVIDIA H100", "NVIDIA 550.54", "/dev/dri/card1", "hardware"}) {
        EXPECT_NE(line.find(part), std::string::npos) << line;
    }
    EXPECT_EQ(line.find('\n'), std::string::npos);
}

} // namespace
} // namespace marion
