#include <marion/core/Error.h>
#include <marion/core/FileIo.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <system_error>
#include <unistd.h>

namespace marion {
namespace {

std::string osReason() {
    return std::strerror(errno);
}

template <class Container> Container readWhole(const std::filesystem::path& path) {
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec)) {
        throw IoError("cannot read " + path.string() + ": it is a directory");
    }
    std::ifstream in(path, std::ios::binary | std::ios::ate);
    if (!in) {
        throw IoError("cannot open " + path.string() + ": " + osReason());
    }
    const std::streamoff size = in.tellg();
    if (size < 0) {
        throw IoError("cannot read " + path.string() + ": its size is unknown");
    }
    Container bytes(static_cast<std::size_t>(size), {});
    in.seekg(0);
    in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size));
    if (in.gcount() != static_cast<std::streamsize>(size)) {
        throw IoError("cannot read " + path.string() + ": " + osReason());
    }
    return bytes;
}

} // namespace

std::vector<std::uint8_t> readFileBytes(const std::filesystem::path& path) {
    return readWhole<std::vector<std::uint8_t>>(path);
}

std::string readFileText(const std::filesystem::path& path) {
    return readWhole<std::string>(path);
}

void writeFileAtomically(const std::filesystem::path& path, std::span<const std::uint8_t> bytes) {
    // Unique per process and call, so concurrent writers of one path never
    // share a temporary file; the last rename wins, whole.
    static std::atomic<unsigned> counter{0};
    std::filesystem::path temporary = path;
    temporary += ".partial-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
    {
        std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
        if (!out) {
            throw IoError("cannot write " + path.string() + ": " + osReason());
        }
        out.write(reinterpret_cast<const char*>(bytes.data()),
                  static_cast<std::streamsize>(bytes.size()));
        out.flush();
        if (!out) {
            const std::string reason = osReason();
            std::error_code ignored;
            std::filesystem::remove(temporary, ignored);
            throw IoError("cannot write " + path.string() + ": " + reason);
        }
    }
    std::error_code ec;
    std::filesystem::rename(temporary, path, ec);
    if (ec) {
        std::error_code ignored;
        std::filesystem::remove(temporary, ignored);
        throw IoError("cannot write " + path.string() + ": " + ec.message());
    }
}

std::filesystem::path shippedFolder(const char* env, const std::filesystem::path& installed,
                                    const std::filesystem::path& buildTree) {
    namespace fs = std::filesystem;
    if (const char* value = std::getenv(env); value != nullptr && *value != '\0') {
        return value;
    }
    std::error_code ec;
    const fs::path executable = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) {
        const fs::path candidate = executable.parent_path().parent_path() / installed;
        if (fs::is_directory(candidate, ec)) {
            return candidate;
        }
    }
    return buildTree;
}

} // namespace marion
