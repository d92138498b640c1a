#include "GeometryParsing.h"

#include <marion/core/Assert.h>

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <system_error>

namespace marion::geometryfile {
namespace {

// from_chars takes no leading '+', which OBJ and PLY writers sometimes emit.
bool stripPlus(std::string_view& text) noexcept {
    if (!text.empty() && text.front() == '+') {
        text.remove_prefix(1);
        return !text.empty() && text.front() != '+' && text.front() != '-';
    }
    return true;
}

template <class T> const char* parseReal(std::string_view text, T& out) noexcept {
    if (!stripPlus(text) || text.empty()) {
        return "is not a number";
    }
    const char* first = text.data();
    const char* last = first + text.size();
    T value = 0;
    const auto [end, error] = std::from_chars(first, last, value);
    if (error == std::errc::result_out_of_range && end == last) {
        // A negative exponent too large for T is an underflow, which rounds
        // to zero; anything else out of range would be infinite.
        const bool underflow =
            text.find("e-") != std::string_view::npos || text.find("E-") != std::string_view::npos;
        if (!underflow) {
            return "is out of range";
        }
        out = text.front() == '-' ? -T{0} : T{0};
        return nullptr;
    }
    if (error != std::errc{} || end != last) {
        return "is not a number";
    }
    if (!std::isfinite(value)) {
        return "is not finite";
    }
    out = value;
    return nullptr;
}

struct IntegerRange {
    std::int64_t low;
    std::int64_t high;
};

IntegerRange integerRange(Scalar type) noexcept {
    switch (type) {
    case Scalar::Int8:
        return {-128, 127};
    case Scalar::UInt8:
        return {0, 255};
    case Scalar::Int16:
        return {-32768, 32767};
    case Scalar::UInt16:
        return {0, 65535};
    case Scalar::Int32:
        return {std::numeric_limits<std::int32_t>::min(), std::numeric_limits<std::int32_t>::max()};
    case Scalar::UInt32:
        return {0, std::numeric_limits<std::uint32_t>::max()};
    case Scalar::Int64:
        return {std::numeric_limits<std::int64_t>::min(), std::numeric_limits<std::int64_t>::max()};
    case Scalar::UInt64:
    case Scalar::Float32:
    case Scalar::Float64:
        break;
    }
    return {0, std::numeric_limits<std::int64_t>::max()};
}

template <class T> T loadBytes(const char* bytes, Endian endian) noexcept {
    std::array<char, sizeof(T)> raw{};
    std::memcpy(raw.data(), bytes, sizeof(T));
    const Endian native = std::endian::native == std::endian::big ? Endian::Big : Endian::Little;
    if (endian != native) {
        std::reverse(raw.begin(), raw.end());
    }
    T value;
    std::memcpy(&value, raw.data(), sizeof(T));
    return value;
}

} // namespace

std::string_view trim(std::string_view text) noexcept {
    while (!text.empty() && isSpace(text.front())) {
        text.remove_prefix(1);
    }
    while (!text.empty() && isSpace(text.back())) {
        text.remove_suffix(1);
    }
    return text;
}

std::string_view nextWord(std::string_view& text) noexcept {
    std::size_t start = 0;
    while (start < text.size() && isSpace(text[start])) {
        ++start;
    }
    std::size_t end = start;
    while (end < text.size() && !isSpace(text[end])) {
        ++end;
    }
    const std::string_view word = text.substr(start, end - start);
    text.remove_prefix(end);
    return word;
}

std::vector<std::string_view> splitWords(std::string_view text) {
    std::vector<std::string_view> words;
    for (std::string_view word = nextWord(text); !word.empty(); word = nextWord(text)) {
        words.push_back(word);
    }
    return words;
}

std::string lowercase(std::string_view text) {
    std::string out(text);
    for (char& c : out) {
        if (c >= 'A' && c <= 'Z') {
            c = static_cast<char>(c - 'A' + 'a');
        }
    }
    return out;
}

bool equalsIgnoreCase(std::string_view a, std::string_view b) noexcept {
    const auto lower = [](char c) {
        return c >= 'A' && c <= 'Z' ? static_cast<char>(c + 32) : c;
    };
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(),
                                              [&](char x, char y) { return lower(x) == lower(y); });
}

std::string excerpt(std::string_view text) {
    constexpr std::size_t LONGEST = 40;
    std::string out = "'";
    for (const char c : text.substr(0, LONGEST)) {
        const bool printable = c >= 0x20 && c < 0x7f;
        out += printable ? c : '?';
    }
    if (text.size() > LONGEST) {
        out += "...";
    }
    return out + "'";
}

const char* parseFloat(std::string_view text, float& out) noexcept {
    return parseReal(text, out);
}

const char* parseDouble(std::string_view text, double& out) noexcept {
    return parseReal(text, out);
}

const char* parseInteger(std::string_view text, std::int64_t& out) noexcept {
    if (!stripPlus(text) || text.empty()) {
        return "is not an integer";
    }
    const char* last = text.data() + text.size();
    const auto [end, error] = std::from_chars(text.data(), last, out);
    if (error == std::errc::result_out_of_range) {
        return "is out of range";
    }
    if (error != std::errc{} || end != last) {
        return "is not an integer";
    }
    return nullptr;
}

std::size_t scalarSize(Scalar type) noexcept {
    switch (type) {
    case Scalar::Int8:
    case Scalar::UInt8:
        return 1;
    case Scalar::Int16:
    case Scalar::UInt16:
        return 2;
    case Scalar::Int32:
    case Scalar::UInt32:
    case Scalar::Float32:
        return 4;
    case Scalar::Int64:
    case Scalar::UInt64:
    case Scalar::Float64:
        return 8;
    }
    return 8;
}

bool isIntegerScalar(Scalar type) noexcept {
    return type != Scalar::Float32 && type != Scalar::Float64;
}

Cursor::Cursor(const std::filesystem::path& file, std::string_view bytes)
    : mFile(file.string())
    , mBytes(bytes) {}

void Cursor::skipSpace() noexcept {
    while (mPos < mBytes.size() && isSpace(mBytes[mPos])) {
        ++mPos;
    }
}

std::string_view Cursor::word() noexcept {
    skipSpace();
    const std::size_t start = mPos;
    while (mPos < mBytes.size() && !isSpace(mBytes[mPos])) {
        ++mPos;
    }
    return mBytes.substr(start, mPos - start);
}

std::string_view Cursor::line() noexcept {
    const std::size_t start = mPos;
    const std::size_t newline = mBytes.find('\n', start);
    const std::size_t end = newline == std::string_view::npos ? mBytes.size() : newline;
    mPos = newline == std::string_view::npos ? mBytes.size() : newline + 1;
    std::string_view text = mBytes.substr(start, end - start);
    if (!text.empty() && text.back() == '\r') {
        text.remove_suffix(1);
    }
    return text;
}

std::string Cursor::where(std::size_t at) const {
    at = std::min(at, mBytes.size());
    if (mBinary) {
        return "byte " + std::to_string(at);
    }
    const auto newlines =
        std::count(mBytes.begin(), mBytes.begin() + static_cast<std::ptrdiff_t>(at), '\n');
    return "line " + std::to_string(newlines + 1);
}

void Cursor::fail(std::size_t at, const std::string& why) const {
    throw DataFileError(mFile, where(at), why);
}

void Cursor::requireRoom(std::uint64_t count, std::uint64_t itemBytes,
                         std::string_view what) const {
    if (itemBytes != 0 && count > left() / itemBytes) {
        fail(std::string(what) + " declares " + std::to_string(count) + " items of at least " +
             std::to_string(itemBytes) + " bytes, but only " + std::to_string(left()) +
             " bytes are left in the file");
    }
}

float Cursor::asciiFloat() {
    skipSpace();
    const std::size_t at = mPos;
    const std::string_view text = word();
    if (text.empty()) {
        fail(at, "the file ends where a number was expected");
    }
    float value = 0.0f;
    if (const char* why = parseFloat(text, value)) {
        fail(at, excerpt(text) + " " + why);
    }
    return value;
}

double Cursor::asciiDouble() {
    skipSpace();
    const std::size_t at = mPos;
    const std::string_view text = word();
    if (text.empty()) {
        fail(at, "the file ends where a number was expected");
    }
    double value = 0.0;
    if (const char* why = parseDouble(text, value)) {
        fail(at, excerpt(text) + " " + why);
    }
    return value;
}

std::int64_t Cursor::asciiInteger() {
    skipSpace();
    const std::size_t at = mPos;
    const std::string_view text = word();
    if (text.empty()) {
        fail(at, "the file ends where an integer was expected");
    }
    std::int64_t value = 0;
    if (const char* why = parseInteger(text, value)) {
        fail(at, excerpt(text) + " " + why);
    }
    return value;
}

double Cursor::asciiValue(Scalar type) {
    if (type == Scalar::Float32) {
        return static_cast<double>(asciiFloat());
    }
    if (type == Scalar::Float64) {
        return asciiDouble();
    }
    skipSpace();
    const std::size_t at = mPos;
    const std::int64_t value = asciiInteger();
    const IntegerRange range = integerRange(type);
    if (value < range.low || value > range.high) {
        fail(at, std::to_string(value) + " is out of range for its integer type");
    }
    return static_cast<double>(value);
}

const char* Cursor::take(std::size_t count) {
    if (count > left()) {
        fail("the file ends " + std::to_string(count - left()) +
             " bytes short of the binary data it declares");
    }
    const char* bytes = mBytes.data() + mPos;
    mPos += count;
    return bytes;
}

double Cursor::binaryReal(Scalar type, Endian endian) {
    if (type == Scalar::Float32) {
        return static_cast<double>(loadBytes<float>(take(4), endian));
    }
    if (type == Scalar::Float64) {
        return loadBytes<double>(take(8), endian);
    }
    return static_cast<double>(binaryInteger(type, endian));
}

std::int64_t Cursor::binaryInteger(Scalar type, Endian endian) {
    const std::size_t at = mPos;
    switch (type) {
    case Scalar::Int8:
        return loadBytes<std::int8_t>(take(1), endian);
    case Scalar::UInt8:
        return loadBytes<std::uint8_t>(take(1), endian);
    case Scalar::Int16:
        return loadBytes<std::int16_t>(take(2), endian);
    case Scalar::UInt16:
        return loadBytes<std::uint16_t>(take(2), endian);
    case Scalar::Int32:
        return loadBytes<std::int32_t>(take(4), endian);
    case Scalar::UInt32:
        return loadBytes<std::uint32_t>(take(4), endian);
    case Scalar::Int64:
        return loadBytes<std::int64_t>(take(8), endian);
    case Scalar::UInt64: {
        const auto value = loadBytes<std::uint64_t>(take(8), endian);
        if (value > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
            fail(at, std::to_string(value) + " is out of range");
        }
        return static_cast<std::int64_t>(value);
    }
    case Scalar::Float32:
    case Scalar::Float64:
        break;
    }
    MARION_ASSERT(false, "Cursor::binaryInteger(): readers check for integer types first");
    return 0;
}

void Cursor::skipBytes(std::uint64_t count, std::string_view what) {
    requireRoom(count, 1, what);
    mPos += static_cast<std::size_t>(count);
}

bool LineReader::next(std::string_view& line) noexcept {
    if (mPos >= mText.size()) {
        return false;
    }
    const std::size_t newline = mText.find('\n', mPos);
    const std::size_t end = newline == std::string_view::npos ? mText.size() : newline;
    line = mText.substr(mPos, end - mPos);
    if (!line.empty() && line.back() == '\r') {
        line.remove_suffix(1);
    }
    mPos = end + 1;
    ++mNumber;
    return true;
}

void failAtLine(const std::filesystem::path& file, std::size_t line, const std::string& why) {
    throw DataFileError(file.string(), "line " + std::to_string(line), why);
}

void addFibre(FibreSet& fibres, const std::filesystem::path& file, const std::string& where,
              std::uint32_t id, std::span<const glm::vec3> points, std::span<const float> radii) {
    try {
        fibres.addFibre(id, points, radii);
    } catch (const DataFileError&) {
        throw;
    } catch (const DataError& error) {
        throw DataFileError(file.string(), where, error.what());
    }
}

bool toFiniteFloat(double value, float& out) noexcept {
    // A double outside float's range has no float value (converting it is
    // undefined behaviour), and NaN fails both comparisons.
    if (!(value >= -static_cast<double>(std::numeric_limits<float>::max()) &&
          value <= static_cast<double>(std::numeric_limits<float>::max()))) {
        return false;
    }
    out = static_cast<float>(value);
    return true;
}

void ByteWriter::text(std::string_view text) {
    mBytes.insert(mBytes.end(), text.begin(), text.end());
}

void ByteWriter::number(float value) {
    std::array<char, 32> buffer{};
    const auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
    text(std::string_view(buffer.data(), static_cast<std::size_t>(result.ptr - buffer.data())));
}

void ByteWriter::number(std::uint64_t value) {
    std::array<char, 24> buffer{};
    const auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
    text(std::string_view(buffer.data(), static_cast<std::size_t>(result.ptr - buffer.data())));
}

template <class T> void ByteWriter::binary(T value, Endian endian) {
    std::array<std::uint8_t, sizeof(T)> raw{};
    std::memcpy(raw.data(), &value, sizeof(T));
    const Endian native = std::endian::native == std::endian::big ? Endian::Big : Endian::Little;
    if (endian != native) {
        std::reverse(raw.begin(), raw.end());
    }
    mBytes.insert(mBytes.end(), raw.begin(), raw.end());
}

void ByteWriter::binaryFloat(float value, Endian endian) {
    binary(value, endian);
}

void ByteWriter::binaryUInt32(std::uint32_t value, Endian endian) {
    binary(value, endian);
}

void ByteWriter::binaryInt32(std::int32_t value, Endian endian) {
    binary(value, endian);
}

void ByteWriter::binaryUInt8(std::uint8_t value) {
    mBytes.push_back(value);
}

} // namespace marion::geometryfile
