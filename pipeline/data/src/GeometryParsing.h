#pragma once
// Shared pieces of the mesh and centre-line readers and writers (OBJ, PLY,
// legacy VTK, SWC, plain text): a cursor over a whole file that reports where
// it broke as "line N" in text and "byte N" in binary, strict number parsing
// that rejects NaN and infinities, and the scalar types of PLY and VTK.

#include <marion/core/Error.h>
#include <marion/data/FibreSet.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace marion::geometryfile {

[[nodiscard]] constexpr bool isSpace(char c) noexcept {
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

// `text` without leading and trailing white space.
[[nodiscard]] std::string_view trim(std::string_view text) noexcept;
// The next white-space separated word of `text`, removed from it; empty when none is left.
[[nodiscard]] std::string_view nextWord(std::string_view& text) noexcept;
// The white-space separated words of `text`.
[[nodiscard]] std::vector<std::string_view> splitWords(std::string_view text);
[[nodiscard]] std::string lowercase(std::string_view text);
[[nodiscard]] bool equalsIgnoreCase(std::string_view a, std::string_view b) noexcept;
// `text` quoted for an error message, shortened when long or binary.
[[nodiscard]] std::string excerpt(std::string_view text);

// Each returns nullptr when the whole of `text` is a finite number of that
// type, else why not ("is not a number", "is not finite", ...). A leading '+'
// is accepted; hexadecimal, NaN and infinities are not.
[[nodiscard]] const char* parseFloat(std::string_view text, float& out) noexcept;
[[nodiscard]] const char* parseDouble(std::string_view text, double& out) noexcept;
[[nodiscard]] const char* parseInteger(std::string_view text, std::int64_t& out) noexcept;

// The numeric types of PLY properties and VTK arrays.
enum class Scalar : std::uint8_t {
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Float32,
    Float64,
};
[[nodiscard]] std::size_t scalarSize(Scalar type) noexcept;
[[nodiscard]] bool isIntegerScalar(Scalar type) noexcept;

enum class Endian : std::uint8_t { Little, Big };

// A read position in a whole file held in memory.
class Cursor {
public:
    Cursor(const std::filesystem::path& file, std::string_view bytes);

    [[nodiscard]] const std::string& file() const noexcept { return mFile; }
    [[nodiscard]] std::size_t position() const noexcept { return mPos; }
    void seek(std::size_t position) noexcept { mPos = position; }
    [[nodiscard]] std::size_t size() const noexcept { return mBytes.size(); }
    [[nodiscard]] std::size_t left() const noexcept { return mBytes.size() - mPos; }
    [[nodiscard]] bool atEnd() const noexcept { return mPos >= mBytes.size(); }
    // From here on, positions are reported as byte offsets rather than lines.
    void setBinary(bool binary) noexcept { mBinary = binary; }
    [[nodiscard]] bool binary() const noexcept { return mBinary; }

    void skipSpace() noexcept;
    // Skips white space and returns the next word; empty at the end of the file.
    [[nodiscard]] std::string_view word() noexcept;
    // The rest of the current line without its "\n" or "\r\n", which is consumed.
    [[nodiscard]] std::string_view line() noexcept;

    // "line N" (text) or "byte N" (binary) for the position `at`.
    [[nodiscard]] std::string where(std::size_t at) const;
    // Throws DataFileError naming the file and where(at).
    [[noreturn]] void fail(std::size_t at, const std::string& why) const;
    [[noreturn]] void fail(const std::string& why) const { fail(mPos, why); }
    // Throws unless `count` items of `itemBytes` bytes each fit in what is
    // left; call it before allocating for counts read from a header.
    void requireRoom(std::uint64_t count, std::uint64_t itemBytes, std::string_view what) const;

    // The next word as a finite number; throws naming its line.
    [[nodiscard]] float asciiFloat();
    [[nodiscard]] double asciiDouble();
    [[nodiscard]] std::int64_t asciiInteger();
    // The next word as a value of `type`: integers exactly, float32 parsed as
    // float so that a written float reads back bit for bit.
    [[nodiscard]] double asciiValue(Scalar type);

    // Binary values; throw at the byte offset when the file ends first.
    [[nodiscard]] double binaryReal(Scalar type, Endian endian);
    [[nodiscard]] std::int64_t binaryInteger(Scalar type, Endian endian);
    void skipBytes(std::uint64_t count, std::string_view what);

private:
    const char* take(std::size_t count);

    std::string mFile;
    std::string_view mBytes;
    std::size_t mPos = 0;
    bool mBinary = false;
};

// Splits text into lines, without their "\n" or "\r\n", numbered from 1.
class LineReader {
public:
    explicit LineReader(std::string_view text) noexcept
        : mText(text) {}
    // The next line, or false at the end of the text.
    bool next(std::string_view& line) noexcept;
    // Number of the line last returned.
    [[nodiscard]] std::size_t number() const noexcept { return mNumber; }

private:
    std::string_view mText;
    std::size_t mPos = 0;
    std::size_t mNumber = 0;
};

// Throws DataFileError for `file` at "line N".
[[noreturn]] void failAtLine(const std::filesystem::path& file, std::size_t line,
                             const std::string& why);

// FibreSet::addFibre, with a DataError turned into a DataFileError at `where`.
void addFibre(FibreSet& fibres, const std::filesystem::path& file, const std::string& where,
              std::uint32_t id, std::span<const glm::vec3> points, std::span<const float> radii);

// `value` as a float when it is finite and within float's range.
[[nodiscard]] bool toFiniteFloat(double value, float& out) noexcept;

// Output bytes of a file being written.
class ByteWriter {
public:
    void text(std::string_view text);
    // Shortest decimal that reads back as exactly `value`.
    void number(float value);
    void number(std::uint64_t value);
    void binaryFloat(float value, Endian endian);
    void binaryUInt32(std::uint32_t value, Endian endian);
    void binaryInt32(std::int32_t value, Endian endian);
    void binaryUInt8(std::uint8_t value);
    [[nodiscard]] const std::vector<std::uint8_t>& bytes() const noexcept { return mBytes; }

private:
    template <class T> void binary(T value, Endian endian);
    std::vector<std::uint8_t> mBytes;
};

} // namespace marion::geometryfile
