#include <marion/core/FileWatcher.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <mutex>
#include <thread>
#include <unistd.h>
#include <vector>

namespace marion {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

class FileWatcherTest : public ::testing::Test {
protected:
    void SetUp() override {
        mRoot = fs::temp_directory_path() /
                ("marion-watch-" + std::to_string(getpid()) + "-" +
                 ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(mRoot);
        fs::create_directories(mRoot / "folder" / "deeper");
    }
    void TearDown() override { fs::remove_all(mRoot); }

    void write(const fs::path& file, const std::string& text) {
        std::ofstream(mRoot / file, std::ios::binary) << text;
    }
    // Waits (bounded) until `done` holds, polling the watcher's own counter.
    static bool waitFor(const std::function<bool()>& done) {
        const auto deadline = std::chrono::steady_clock::now() + 20s;
        while (!done()) {
            if (std::chrono::steady_clock::now() > deadline) {
                return false;
            }
            std::this_thread::sleep_for(1ms);
        }
        return true;
    }

    fs::path mRoot;
};

TEST_F(FileWatcherTest, StampsSeeSizeTimeAndFilesComingAndGoing) {
    write("a.json", "{}");
    const auto stamps = [&] {
        FileStamps s;
        s.add(mRoot / "a.json");
        s.add(mRoot / "missing.tif");
        s.add(mRoot / "folder");
        return s;
    };
    const FileStamps before = stamps();
    EXPECT_EQ(before, stamps());
    EXPECT_EQ(before.size(), 3u) << "a file, a missing one and the folder (no file in it yet)";
    write("folder/deeper/slice.tif", "1");
    EXPECT_NE(stamps(), before) << "a file below a watched folder";
    const FileStamps withSlice = stamps();
    write("a.json", "{ }");
    EXPECT_NE(stamps(), withSlice) << "a size change";
    const FileStamps grown = stamps();
    write("missing.tif", "");
    EXPECT_NE(stamps(), grown) << "a missing file that appears";

    FileStamps presets;
    presets.addFiles(mRoot, ".json");
    EXPECT_EQ(presets.size(), 1u) << "only the folder's own *.json";
    FileStamps none;
    none.addFiles(mRoot / "nowhere", ".json");
    EXPECT_EQ(none.size(), 0u);
}

TEST_F(FileWatcherTest, ASettledChangeIsHandledOnceAndARefusedOneAgain) {
    write("scene.so", "build 1");
    const auto stamp = [&] {
        FileStamps s;
        s.add(mRoot / "scene.so");
        return s;
    };
    std::atomic<int> calls{0};
    std::atomic<bool> accept{false};
    FileWatcher watcher(
        5ms, stamp,
        [&](const FileStamps&) {
            ++calls;
            return accept.load();
        },
        stamp());
    // Nothing changed: polls, no call.
    ASSERT_TRUE(waitFor([&] { return watcher.polls() >= 5; }));
    EXPECT_EQ(calls.load(), 0);
    write("scene.so", "build 22");
    // Refused (not ready): offered again at later polls.
    ASSERT_TRUE(waitFor([&] { return calls.load() >= 2; }));
    accept = true;
    const int taken = [&] {
        (void)waitFor([&] { return calls.load() >= 3; });
        return calls.load();
    }();
    // Handled: no more calls for the same state.
    const std::uint64_t polled = watcher.polls();
    ASSERT_TRUE(waitFor([&] { return watcher.polls() >= polled + 5; }));
    EXPECT_LE(calls.load(), taken + 1) << "one call may have been under way";
}

TEST_F(FileWatcherTest, AFileStillBeingWrittenWaitsUntilItStaysTheSame) {
    write("stack.tif", "0");
    // A writer that appends between every two polls for the first six: the
    // stamp function itself writes, so every poll sees another state.
    std::string text = "0";
    int writes = 0;
    const auto stamp = [&] {
        if (writes < 6) {
            text += std::string(100, char('a' + writes++));
            write("stack.tif", text);
        }
        FileStamps s;
        s.add(mRoot / "stack.tif");
        return s;
    };
    std::mutex mutex;
    std::vector<std::string> seen;
    const FileStamps handled = [&] {
        FileStamps s;
        s.add(mRoot / "stack.tif");
        return s;
    }();
    FileWatcher watcher(
        2ms, stamp,
        [&](const FileStamps&) {
            std::ifstream in(mRoot / "stack.tif", std::ios::binary);
            const std::lock_guard lock(mutex);
            seen.emplace_back(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
            return true;
        },
        handled);
    ASSERT_TRUE(waitFor([&] { return watcher.polls() >= 12; }));
    watcher.requestStop();
    const std::lock_guard lock(mutex);
    ASSERT_EQ(seen.size(), 1u) << "read once, when it stayed the same for a poll";
    EXPECT_EQ(seen.front().size(), 601u);
}

TEST_F(FileWatcherTest, StoppingWakesTheThreadAtOnce) {
    const auto start = std::chrono::steady_clock::now();
    {
        FileWatcher watcher(
            1h, [] { return FileStamps{}; }, [](const FileStamps&) { return true; }, {});
        watcher.requestStop();
    }
    EXPECT_LT(std::chrono::steady_clock::now() - start, 30s);
}

} // namespace
} // namespace marion
