#pragma once
// Marion's typed errors: bad data, bad configuration, bad requests and
// failures of the platform (EGL, GL, codecs). They are thrown where the
// problem is found and caught at a boundary (a CLI's main, a server request),
// where their message is shown to a person; the process stays up.
// Bugs in Marion itself are not errors but contract violations: see Assert.h.

#include <marion/core/Export.h>

#include <stdexcept>
#include <string>
#include <system_error>

namespace marion {

// Base of every error Marion throws on purpose; what() is a complete sentence
// that says what failed and why.
class MARION_EXPORT Error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// EGL display, device or context could not be set up as asked.
class MARION_EXPORT DeviceError : public Error {
public:
    using Error::Error;
};

// The GL driver refused something (incomplete framebuffer, failed allocation).
class MARION_EXPORT GlError : public Error {
public:
    using Error::Error;
};

// A shader failed to load, preprocess, compile or link. file() and line() name
// the source file and line the first message refers to (after resolving
// #include), or are empty / 0 when the driver did not say.
class MARION_EXPORT ShaderError : public Error {
public:
    ShaderError(const std::string& message, std::string file, int line);
    [[nodiscard]] const std::string& file() const noexcept { return mFile; }
    [[nodiscard]] int line() const noexcept { return mLine; }

private:
    std::string mFile;
    int mLine;
};

// A resource dictionary has no entry with the ID asked for.
class MARION_EXPORT ResourceNotFound : public Error {
public:
    ResourceNotFound(std::string kind, std::string id);
    [[nodiscard]] const std::string& kind() const noexcept { return mKind; }
    [[nodiscard]] const std::string& id() const noexcept { return mId; }

private:
    std::string mKind;
    std::string mId;
};

// A resource ID exists but holds another type, or was made from another
// description, than the one asked for.
class MARION_EXPORT ResourceConflict : public Error {
public:
    using Error::Error;
};

// Data that breaks its own invariants: a mesh index out of range, a volume
// whose size does not match its voxels. Loaders derive more precise errors.
class MARION_EXPORT DataError : public Error {
public:
    using Error::Error;
};

// A data file (volume, mesh, centre-lines, manifest) is malformed. what()
// reads "FILE: WHERE: WHY", where WHERE says where it broke ("line 12",
// "byte 4096", "page 3", "header").
class MARION_EXPORT DataFileError : public DataError {
public:
    DataFileError(std::string file, std::string where, std::string why);
    [[nodiscard]] const std::string& file() const noexcept { return mFile; }
    [[nodiscard]] const std::string& where() const noexcept { return mWhere; }
    [[nodiscard]] const std::string& why() const noexcept { return mWhy; }

private:
    std::string mFile;
    std::string mWhere;
    std::string mWhy;
};

// A file could not be read or written; the message names the path and the
// operating system's reason.
class MARION_EXPORT IoError : public Error {
public:
    using Error::Error;
    IoError(const std::string& message, std::error_code code);
    // The operating system's error, when one was the cause; else empty.
    [[nodiscard]] std::error_code code() const noexcept { return mCode; }
    // The disk, a quota or the file-size limit was full (ENOSPC, EDQUOT,
    // EFBIG): the caller may say "no space" rather than "failed".
    [[nodiscard]] bool outOfSpace() const noexcept;

private:
    std::error_code mCode;
};

// An image could not be encoded, decoded, read or written.
class MARION_EXPORT ImageError : public Error {
public:
    using Error::Error;
};

// A command-line option, configuration file entry or environment variable is
// malformed or out of range.
class MARION_EXPORT ConfigError : public Error {
public:
    using Error::Error;
};

} // namespace marion
