#include <marion/core/Assert.h>
#include <marion/core/Error.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <utility>

namespace marion {

IoError::IoError(const std::string& message, std::error_code code)
    : Error(message)
    , mCode(code) {}

bool IoError::outOfSpace() const noexcept {
    return mCode == std::errc::no_space_on_device || mCode == std::errc::file_too_large ||
           mCode == std::error_code(EDQUOT, std::generic_category());
}

ShaderError::ShaderError(const std::string& message, std::string file, int line)
    : Error(message)
    , mFile(std::move(file))
    , mLine(line) {}

ResourceNotFound::ResourceNotFound(std::string kind, std::string id)
    : Error("no " + kind + " with ID \"" + id + "\" in this context's resources")
    , mKind(std::move(kind))
    , mId(std::move(id)) {}

DataFileError::DataFileError(std::string file, std::string where, std::string why)
    : DataError(file + ": " + where + ": " + why)
    , mFile(std::move(file))
    , mWhere(std::move(where))
    , mWhy(std::move(why)) {}

namespace detail {
void contractViolation(const char* condition, const char* message, const char* file,
                       int line) noexcept {
    // stderr directly: the logger may be what is broken.
    std::fprintf(stderr, "%s:%d: contract violated: %s (%s)\n", file, line, message, condition);
    std::fflush(stderr);
    std::abort();
}
} // namespace detail

} // namespace marion
