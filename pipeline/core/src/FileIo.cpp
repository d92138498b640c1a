#include <marion/core/Error.h>
#include <marion/core/FileIo.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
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

std::error_code writeAll(int fd, std::span<const std::uint8_t> bytes) {
    std::size_t written = 0;
    while (written < bytes.size()) {
        const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (n <= 0) {
            return n < 0 ? std::error_code(errno, std::generic_category())
                         : std::make_error_code(std::errc::io_error);
        }
        written += static_cast<std::size_t>(n);
    }
    return {};
}

void writeFileAtomically(const std::filesystem::path& path, std::span<const std::uint8_t> bytes) {
    // Unique per process and call, so concurrent writers of one path never
    // share a temporary file; the last rename wins, whole. Its name ends in
    // neither the path's extension nor a dot-less one a folder reader looks
    // for ("x.json.partial-12-0").
    static std::atomic<unsigned> counter{0};
    std::filesystem::path temporary = path;
    temporary += ".partial-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
    const auto fail = [&](const std::error_code& code, bool remove) {
        if (remove) {
            std::error_code ignored;
            std::filesystem::remove(temporary, ignored);
        }
        throw IoError("cannot write " + path.string() + ": " + code.message(), code);
    };
    const auto lastError = [] {
        return std::error_code(errno, std::generic_category());
    };
    const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) {
        fail(lastError(), false);
    }
    if (const std::error_code code = writeAll(fd, bytes)) {
        ::close(fd);
        fail(code, true);
    }
    // On disk before the rename makes it the file: after a crash the path
    // holds the old bytes or the new, never an empty file (a full disk can
    // also surface only here, when the file system allocates late).
    if (::fsync(fd) != 0) {
        const std::error_code code = lastError();
        ::close(fd);
        fail(code, true);
    }
    if (::close(fd) != 0) {
        fail(lastError(), true);
    }
    std::error_code ec;
    std::filesystem::rename(temporary, path, ec);
    if (ec) {
        fail(ec, true);
    }
    // The rename itself is durable once its folder is.
    const std::filesystem::path folder = path.has_parent_path() ? path.parent_path() : ".";
    if (const int dir = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); dir >= 0) {
        (void)::fsync(dir);
        ::close(dir);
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
