// Whole-file writes (pipeline/core/FileIo.h): a write replaces the file
// whole or leaves it as it was, leaves no temporary file behind, and a
// failure says why with the system's error, a full disk among them; a
// write to a pipe goes through whole or says the reader has gone.

#include "TestSupport.h"

#include <marion/core/Error.h>
#include <marion/core/FileIo.h>

#include <gtest/gtest.h>

#include <csignal>
#include <fcntl.h>
#include <sys/resource.h>
#include <thread>
#include <unistd.h>

using namespace marion;

namespace {

std::vector<std::uint8_t> bytesOf(const std::string& text) {
    return {text.begin(), text.end()};
}

std::vector<std::string> filesIn(const std::filesystem::path& folder) {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(folder)) {
        names.push_back(entry.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    return names;
}

TEST(FileIoTest, AnAtomicWriteReplacesTheFileWholeAndLeavesNothingElse) {
    test::ScratchDir scratch;
    const std::filesystem::path file = scratch.path() / "view.json";
    writeFileAtomically(file, bytesOf("first"));
    writeFileAtomically(file, bytesOf("second, longer"));
    EXPECT_EQ(readFileText(file), "second, longer");
    writeFileAtomically(file, bytesOf(""));
    EXPECT_EQ(readFileText(file), "");
    EXPECT_EQ(filesIn(scratch.path()), std::vector<std::string>{"view.json"});
}

TEST(FileIoTest, AWriteIntoAMissingFolderNamesThePathAndTheSystemsReason) {
    test::ScratchDir scratch;
    const std::filesystem::path file = scratch.path() / "missing" / "view.json";
    try {
        writeFileAtomically(file, bytesOf("x"));
        FAIL() << "no error";
    } catch (const IoError& error) {
        EXPECT_NE(std::string(error.what()).find(file.string()), std::string::npos);
        EXPECT_EQ(error.code(), std::errc::no_such_file_or_directory);
        EXPECT_FALSE(error.outOfSpace());
    }
}

// The file-size limit (RLIMIT_FSIZE) stands in for a full disk: the write
// fails part-way like ENOSPC does. ctest runs each test in its own process,
// so the limit and SIGXFSZ's disposition are restored for nobody else.
TEST(FileIoTest, AFullDiskLeavesTheOldFileIntactAndSaysItIsOutOfSpace) {
    test::ScratchDir scratch;
    const std::filesystem::path file = scratch.path() / "story.json";
    writeFileAtomically(file, bytesOf("the old story"));

    rlimit saved{};
    ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
    rlimit small = saved;
    small.rlim_cur = 4096;
    auto* const previousHandler = std::signal(SIGXFSZ, SIG_IGN); // EFBIG instead of a kill
    ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
    bool threw = false;
    try {
        writeFileAtomically(file, std::vector<std::uint8_t>(64 * 1024, 'x'));
    } catch (const IoError& error) {
        threw = true;
        EXPECT_TRUE(error.outOfSpace()) << error.what();
        EXPECT_EQ(error.code(), std::errc::file_too_large);
    }
    ::setrlimit(RLIMIT_FSIZE, &saved);
    std::signal(SIGXFSZ, previousHandler);
    EXPECT_TRUE(threw);
    EXPECT_EQ(readFileText(file), "the old story");
    EXPECT_EQ(filesIn(scratch.path()), std::vector<std::string>{"story.json"});
}

TEST(FileIoTest, OutOfSpaceIsTheFullDiskCodesOnly) {
    EXPECT_TRUE(IoError("x", std::make_error_code(std::errc::no_space_on_device)).outOfSpace());
    EXPECT_TRUE(IoError("x", std::error_code(EDQUOT, std::generic_category())).outOfSpace());
    EXPECT_FALSE(IoError("x", std::make_error_code(std::errc::permission_denied)).outOfSpace());
    EXPECT_FALSE(IoError("x").outOfSpace());
}

TEST(FileIoTest, AWriteToAPipeGoesThroughWholeInManyShortWrites) {
    int fds[2];
    ASSERT_EQ(::pipe2(fds, O_CLOEXEC), 0);
    // Four times a pipe's default buffer: the writer blocks and resumes.
    std::vector<std::uint8_t> bytes(256 * 1024);
    for (std::size_t i = 0; i < bytes.size(); ++i) {
        bytes[i] = static_cast<std::uint8_t>(i * 7);
    }
    std::vector<std::uint8_t> read;
    std::thread reader([&] {
        std::uint8_t chunk[1000]; // an odd size, so reads and writes do not line up
        ssize_t n = 0;
        while ((n = ::read(fds[0], chunk, sizeof chunk)) > 0) {
            read.insert(read.end(), chunk, chunk + n);
        }
    });
    const std::error_code error = writeAll(fds[1], bytes);
    ::close(fds[1]);
    reader.join();
    ::close(fds[0]);
    EXPECT_FALSE(error) << error.message();
    EXPECT_EQ(read, bytes);
}

TEST(FileIoTest, AWriteToAPipeWithoutAReaderSaysBrokenPipe) {
    int fds[2];
    ASSERT_EQ(::pipe2(fds, O_CLOEXEC), 0);
    ::close(fds[0]);
    auto* const previousHandler = std::signal(SIGPIPE, SIG_IGN); // EPIPE instead of a kill
    const std::error_code error = writeAll(fds[1], bytesOf("a frame nobody reads"));
    std::signal(SIGPIPE, previousHandler);
    ::close(fds[1]);
    EXPECT_EQ(error, std::errc::broken_pipe);
}

} // namespace
