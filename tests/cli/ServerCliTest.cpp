// marion-server's command line.
#include "TestSupport.h"

#include <gtest/gtest.h>

#include <sstream>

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

} // namespace
} // namespace marion
