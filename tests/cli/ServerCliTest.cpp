// marion-server's command line.
#include "TestSupport.h"

#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace marion {
namespace {

TEST(ServerCliTest, ListDevicesPrintsOneLinePerDeviceAndExitsZero) {
    const auto result =
        test::runProcess({MARION_SERVER_EXE, "--list-devices", "--log-level", "off"});
    ASSERT_EQ(result.exitCode, 0) << result.output;
    std::istringstream lines(result.output);
    std::string line;
    int count = 0;
    while (std::getline(lines, line)) {
        EXPECT_EQ(line.rfind(std::to_string(count) + ": ", 0), 0u) << line;
        EXPECT_NE(line.find("| driver "), std::string::npos) << line;
        ++count;
    }
    EXPECT_GE(count, 1);
}

TEST(ServerCliTest, UnknownOptionsAreRefusedClearly) {
    const auto result = test::runProcess({MARION_SERVER_EXE, "--no-such-flag"});
    EXPECT_EQ(result.exitCode, 2);
    EXPECT_NE(result.output.find("no-such-flag"), std::string::npos) << result.output;
}

TEST(ServerCliTest, BadLogLevelIsRefused) {
    const auto result =
        test::runProcess({MARION_SERVER_EXE, "--list-devices", "--log-level", "loud"});
    EXPECT_EQ(result.exitCode, 1);
    EXPECT_NE(result.output.find("loud"), std::string::npos) << result.output;
}

TEST(ServerCliTest, BadSettingsAreRefusedBeforeThePortIsTaken) {
    const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
        {{"--jpeg-quality", "0"}, "--jpeg-quality must be 1..100"},
        {{"--encode-threads", "65"}, "--encode-threads must be 0..64"},
        {{"--encode-threads", "-1"}, "--encode-threads must be 0..64"},
        {{"--max-width", "5"}, "--max-width"},
        {{"--workers", "-1"}, "--workers"},
        {{"--host", "not an address"}, "not an IP address"},
        {{"--gpus", "99"}, "99"},
        {{"--manifest", "/no/such/cell.json"}, "/no/such/cell.json"},
        {{"--allowed-origins", "cells.example.org"}, "--allowed-origins"},
        {{"--allowed-origins", "https://cells.example.org/"}, "\"https://cells.example.org/\""},
        {{"--allowed-origins", "*,https://cells.example.org"}, "stands alone"},
        {{"--header-timeout", "0"}, "--header-timeout must be 1..3600 seconds"},
        {{"--port", "70000"}, "--port"},
        {{"--watch-shaders", "-1"}, "--watch-shaders must be 0..3600"},
        {{"--cost-settings", "maybe"}, "--cost-settings must be on or off"},
        {{"--watch-scenes", "nan"}, "--watch-scenes must be 0..3600"},
        {{"--watch-presets", "-2"}, "--watch-presets must be 0..3600"},
        {{"--frame-cache-mb", "-1"}, "--frame-cache-mb must be 0..1048576"},
        {{"--reproject", "sometimes"}, "--reproject must be off, busy or always"},
        {{"--reproject-wait-ms", "-5"}, "--reproject-wait-ms must be 0..60000"},
        {{"--reproject-max-deg", "0"}, "--reproject-max-deg must be in (0, 45]"},
        {{"--reproject-max-dolly", "nan"}, "--reproject-max-dolly must be 0..1"},
        {{"--deadline-ms", "0"}, "--deadline-ms must be 1..60000"},
        {{"--deadline-ms", "200", "--balancer", "least-queue"},
         "--deadline-ms needs --balancer cost"},
        {{"--watch-data", "0"}, "--watch-data must be 0.05..3600 seconds"},
        {{"--watch-data", "-1"}, "--watch-data must be 0.05..3600 seconds"},
        {{"--watch-data", "nan"}, "--watch-data must be 0.05..3600 seconds"},
        {{"--watch-data", "inf"}, "--watch-data must be 0.05..3600 seconds"},
        {{"--watch-data", "3601"}, "--watch-data must be 0.05..3600 seconds"},
        {{"--watch-data", "0.01"}, "--watch-data must be 0.05..3600 seconds"},
        {{"--watch-data", "soon"}, "watch-data"},
        {{"--watch-data", "1"}, "--watch-data needs --manifest"},
        {{"--presets", "/no/such/presets"}, "--presets /no/such/presets is not a folder"},
        {{"--render-scene", "/no/such/scene.so"}, "/no/such/scene.so: no such file"},
        {{"--render-scene", MARION_TEST_SCENE_DIR "/marion-cell-data.so"}, "is a data scene"},
        {{"--data-scene", MARION_TEST_PLUGIN_DIR "/marion-test-wrong-abi-scene.so"},
         "scene ABI version"},
    };
    for (const auto& [arguments, expected] : cases) {
        std::vector<std::string> command{MARION_SERVER_EXE, "--port", "0", "--log-level", "off"};
        command.insert(command.end(), arguments.begin(), arguments.end());
        const auto result = test::runProcess(command);
        EXPECT_NE(result.exitCode, 0) << arguments.front();
        EXPECT_NE(result.output.find(expected), std::string::npos)
            << arguments.front() << ": " << result.output;
        EXPECT_EQ(result.output.find("listening on"), std::string::npos) << result.output;
    }
}

} // namespace
} // namespace marion
