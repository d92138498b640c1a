#pragma once
// Small helpers shared by the test suites: scratch folders and running the
// project's programs.

#include <marion/core/Image.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace marion::test {

// A fresh folder under the test temp dir, removed with everything in it.
class ScratchDir {
public:
    ScratchDir();
    ~ScratchDir();
    ScratchDir(const ScratchDir&) = delete;
    ScratchDir& operator=(const ScratchDir&) = delete;
    ScratchDir(ScratchDir&&) = delete;
    ScratchDir& operator=(ScratchDir&&) = delete;

    [[nodiscard]] const std::filesystem::path& path() const noexcept { return mPath; }
    // Writes `text` to `relative` inside the folder (creating sub-folders).
    // Returns the file's path; callers often only want it written.
    // NOLINTNEXTLINE(modernize-use-nodiscard)
    std::filesystem::path write(const std::string& relative, const std::string& text) const;

private:
    std::filesystem::path mPath;
};

struct ProcessResult {
    int exitCode = -1;  // -1 when killed by a signal
    std::string output; // stdout and stderr together
};

// A smooth, rendering-like RGBA8 picture: a shaded disc on a gradient, its
// centre `shift` pixels right of the middle (a camera that moved a little).
[[nodiscard]] Image shadedDisc(int width, int height, int shift = 0);

// Runs `arguments` (the first is the program) and waits for it.
[[nodiscard]] ProcessResult runProcess(const std::vector<std::string>& arguments);

// The file or folder `relative` under ../shared/data (real cell data beside
// the project, never committed), or an empty path when it is absent.
[[nodiscard]] std::filesystem::path sharedData(const std::string& relative);

// The committed test fixture `relative` under tests/data.
[[nodiscard]] std::filesystem::path testData(const std::string& relative);

// Skips the current test, saying which shared data file is missing.
// `variable` names the declared path, so it cannot be parenthesised.
// NOLINTNEXTLINE(bugprone-macro-parentheses)
#define MARION_REQUIRE_SHARED_DATA(variable, relative)                                             \
    const std::filesystem::path variable = ::marion::test::sharedData(relative);                   \
    if (variable.empty()) {                                                                        \
        GTEST_SKIP() << "shared data " << (relative) << " is absent (../shared/data beside the "   \
                     << "project); skipping";                                                      \
    }

// `bytes` with a few bytes changed, inserted, removed, or the end cut off:
// a deterministic stand-in for a fuzzer (xorshift; `state` is the seed and
// advances with every call).
[[nodiscard]] std::string mutateBytes(const std::string& bytes, std::uint64_t& state);

// Mean of (R+G+B)/3 over the rectangle [x0,x1) x [y0,y1), y from the top.
[[nodiscard]] double meanLuminance(const ImageView& image, int x0, int y0, int x1, int y1);

} // namespace marion::test
