#include "TestSupport.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sys/wait.h>
#include <unistd.h>

namespace marion::test {

Image shadedDisc(int width, int height, int shift) {
    Image image(width, height, PixelFormat::RGBA8);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            const double u = (x - shift - width * 0.5) / (height * 0.35);
            const double v = (y - height * 0.5) / (height * 0.35);
            const double r2 = u * u + v * v;
            std::uint8_t* p = image.pixel(x, y);
            if (r2 < 1.0) {
                const double shade = 0.3 + 0.7 * std::sqrt(1.0 - r2) * (0.6 - 0.4 * v);
                p[0] = static_cast<std::uint8_t>(std::clamp(shade * 230.0, 0.0, 255.0));
                p[1] = static_cast<std::uint8_t>(std::clamp(shade * 120.0, 0.0, 255.0));
                p[2] = static_cast<std::uint8_t>(std::clamp(shade * 90.0, 0.0, 255.0));
            } else {
                p[0] = 27;
                p[1] = 30;
                p[2] = static_cast<std::uint8_t>(38 + y * 20 / height);
            }
            p[3] = 255;
        }
    }
    return image;
}

ScratchDir::ScratchDir() {
    static std::atomic<int> counter{0};
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = "marion-";
    if (info != nullptr) {
        name += std::string(info->test_suite_name()) + "." + info->name();
    }
    name += "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
    for (char& c : name) {
        if (c == '/') {
            c = '_';
        }
    }
    mPath = std::filesystem::path(::testing::TempDir()) / name;
    std::filesystem::remove_all(mPath);
    std::filesystem::create_directories(mPath);
}

ScratchDir::~ScratchDir() {
    std::error_code ignored;
    std::filesystem::remove_all(mPath, ignored);
}

std::filesystem::path ScratchDir::write(const std::string& relative,
                                        const std::string& text) const {
    const std::filesystem::path file = mPath / relative;
    std::filesystem::create_directories(file.parent_path());
    std::ofstream(file, std::ios::binary) << text;
    return file;
}

ProcessResult runProcess(const std::vector<std::string>& arguments) {
    // popen runs a shell: quote every argument for it.
    std::string command;
    for (const std::string& argument : arguments) {
        std::string quoted = "'";
        for (const char c : argument) {
            quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
        }
        command += quoted + "' ";
    }
    command += "2>&1";
    ProcessResult result;
    FILE* pipe = ::popen(command.c_str(), "r");
    if (pipe == nullptr) {
        result.output = "popen failed";
        return result;
    }
    std::array<char, 4096> buffer{};
    std::size_t read = 0;
    while ((read = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) {
        result.output.append(buffer.data(), read);
    }
    const int status = ::pclose(pipe);
    result.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return result;
}

std::filesystem::path sharedData(const std::string& relative) {
    const std::filesystem::path path = std::filesystem::path(MARION_SHARED_DATA_DIR) / relative;
    std::error_code ec;
    return std::filesystem::exists(path, ec) ? path : std::filesystem::path();
}

std::filesystem::path testData(const std::string& relative) {
    return std::filesystem::path(MARION_TEST_DATA_DIR) / relative;
}

std::string mutateBytes(const std::string& bytes, std::uint64_t& state) {
    const auto next = [&state] {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        return state;
    };
    static constexpr char INTERESTING[] = {'0',  '9', '-', '+', '.',  'e',    ' ',    '\n',
                                           '\r', '/', '#', 'n', '\0', '\x7f', '\xff', '\x80'};
    std::string out = bytes;
    const std::uint64_t edits = 1 + next() % 4;
    for (std::uint64_t e = 0; e < edits && !out.empty(); ++e) {
        const std::size_t at = next() % out.size();
        const char c = next() % 2 == 0 ? INTERESTING[next() % sizeof(INTERESTING)]
                                       : static_cast<char>(next() & 0xff);
        switch (next() % 5) {
        case 0:
            out.insert(at, 1, c);
            break;
        case 1:
            out.erase(at, 1);
            break;
        case 2:
            out.resize(at);
            break;
        default:
            out[at] = c;
        }
    }
    return out;
}

double meanLuminance(const ImageView& image, int x0, int y0, int x1, int y1) {
    double sum = 0.0;
    long count = 0;
    for (int y = y0; y < y1; ++y) {
        for (int x = x0; x < x1; ++x) {
            const std::uint8_t* p = image.pixel(x, y);
            sum += (p[0] + p[1] + p[2]) / 3.0;
            ++count;
        }
    }
    return count > 0 ? sum / static_cast<double>(count) : 0.0;
}

} // namespace marion::test
