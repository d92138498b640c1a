#include "ZarrCodecs.h"

#include <marion/core/Error.h>

#include <array>
#include <blosc.h>
#include <climits>
#include <memory>
#include <zlib.h>
#include <zstd.h>

namespace marion::detail::zarr {
namespace {

std::string bytes(std::size_t count) {
    return std::to_string(count) + (count == 1 ? " byte" : " bytes");
}

std::vector<std::uint8_t> decodeBlosc(std::span<const std::uint8_t> input, std::size_t capacity,
                                      const std::string& file, const std::string& where) {
    // blosc_cbuffer_validate checks the header against the buffer's length
    // before anything reads past the 16 header bytes.
    std::size_t size = 0;
    if (input.size() < BLOSC_MIN_HEADER_LENGTH ||
        blosc_cbuffer_validate(input.data(), input.size(), &size) != 0) {
        throw DataFileError(file, where,
                            "not a valid blosc buffer (" + bytes(input.size()) +
                                ", header inconsistent with its length)");
    }
    if (size > capacity) {
        throw DataFileError(file, where,
                            "blosc header says " + bytes(size) + ", more than the chunk's " +
                                bytes(capacity));
    }
    std::vector<std::uint8_t> out(size);
    if (size == 0) {
        return out;
    }
    // The context call: no global state, so chunks decode on several threads.
    const int got = blosc_decompress_ctx(input.data(), out.data(), out.size(), 1);
    if (got < 0 || static_cast<std::size_t>(got) != size) {
        throw DataFileError(file, where, "blosc data is corrupt (decompression failed)");
    }
    return out;
}

std::vector<std::uint8_t> decodeZstd(std::span<const std::uint8_t> input, std::size_t capacity,
                                     const std::string& file, const std::string& where) {
    const unsigned long long declared = ZSTD_getFrameContentSize(input.data(), input.size());
    if (declared == ZSTD_CONTENTSIZE_ERROR) {
        throw DataFileError(file, where, "not a zstd frame");
    }
    if (declared != ZSTD_CONTENTSIZE_UNKNOWN && declared > capacity) {
        throw DataFileError(file, where,
                            "zstd frame says " + std::to_string(declared) +
                                " bytes, more than the chunk's " + bytes(capacity));
    }
    const std::unique_ptr<ZSTD_DCtx, decltype(&ZSTD_freeDCtx)> context(ZSTD_createDCtx(),
                                                                       &ZSTD_freeDCtx);
    if (!context) {
        throw DataFileError(file, where, "zstd cannot allocate a decompression context");
    }
    // One pass into a buffer of the chunk's size; a frame that decodes to
    // more fails with "destination buffer is too small".
    std::vector<std::uint8_t> out(capacity);
    const std::size_t got =
        ZSTD_decompressDCtx(context.get(), out.data(), out.size(), input.data(), input.size());
    if (ZSTD_isError(got) != 0) {
        throw DataFileError(file, where,
                            std::string("zstd data is corrupt: ") + ZSTD_getErrorName(got));
    }
    out.resize(got);
    return out;
}

std::vector<std::uint8_t> decodeDeflate(std::span<const std::uint8_t> input, std::size_t capacity,
                                        bool gzip, const std::string& file,
                                        const std::string& where) {
    const char* name = gzip ? "gzip" : "zlib";
    z_stream stream{};
    // 15-bit window; +16 reads a gzip header and trailer instead of zlib's.
    if (inflateInit2(&stream, gzip ? 15 + 16 : 15) != Z_OK) {
        throw DataFileError(file, where, std::string(name) + " cannot be initialised");
    }
    const std::unique_ptr<z_stream, decltype(&inflateEnd)> guard(&stream, &inflateEnd);
    // One spare byte: output that fills it is more than the chunk holds.
    std::vector<std::uint8_t> out(capacity + 1);
    std::size_t consumed = 0;
    std::size_t produced = 0;
    int status = Z_OK;
    while (status == Z_OK) {
        const std::size_t inChunk = std::min<std::size_t>(input.size() - consumed, UINT_MAX);
        const std::size_t outChunk = std::min<std::size_t>(out.size() - produced, UINT_MAX);
        if (outChunk == 0) {
            break;
        }
        // zlib's API is not const-correct; it does not write its input.
        stream.next_in = const_cast<Bytef*>(input.data() + consumed);
        stream.avail_in = static_cast<uInt>(inChunk);
        stream.next_out = out.data() + produced;
        stream.avail_out = static_cast<uInt>(outChunk);
        status = inflate(&stream, Z_NO_FLUSH);
        const std::size_t read = inChunk - stream.avail_in;
        const std::size_t written = outChunk - stream.avail_out;
        consumed += read;
        produced += written;
        if (status == Z_BUF_ERROR || (status == Z_OK && read == 0 && written == 0)) {
            break; // the input ended before the stream did
        }
    }
    if (produced > capacity) {
        throw DataFileError(file, where,
                            std::string(name) + " data decompresses to more than the chunk's " +
                                bytes(capacity));
    }
    if (status != Z_STREAM_END) {
        throw DataFileError(
            file, where,
            std::string(name) + " data is " +
                (status == Z_DATA_ERROR || status == Z_NEED_DICT
                     ? "corrupt" +
                           (stream.msg != nullptr ? std::string(": ") + stream.msg : std::string())
                     : "truncated (the stream does not end)"));
    }
    out.resize(produced);
    return out;
}

std::vector<std::uint8_t> checkCrc32c(std::span<const std::uint8_t> input, const std::string& file,
                                      const std::string& where) {
    if (input.size() < 4) {
        throw DataFileError(file, where,
                            "too short for its crc32c checksum (" + bytes(input.size()) + ")");
    }
    const std::span<const std::uint8_t> data = input.first(input.size() - 4);
    const std::uint8_t* stored = input.data() + data.size();
    const std::uint32_t expected = std::uint32_t{stored[0]} | std::uint32_t{stored[1]} << 8 |
                                   std::uint32_t{stored[2]} << 16 | std::uint32_t{stored[3]} << 24;
    if (crc32c(data) != expected) {
        throw DataFileError(file, where, "crc32c checksum does not match (corrupt data)");
    }
    return {data.begin(), data.end()};
}

// The reflected Castagnoli polynomial's table, made at compile time.
constexpr std::array<std::uint32_t, 256> CRC32C_TABLE = [] {
    std::array<std::uint32_t, 256> table{};
    for (std::uint32_t i = 0; i < 256; ++i) {
        std::uint32_t value = i;
        for (int bit = 0; bit < 8; ++bit) {
            value = (value & 1u) != 0 ? (value >> 1) ^ 0x82F63B78u : value >> 1;
        }
        table[i] = value;
    }
    return table;
}();

} // namespace

const char* bytesCodecName(BytesCodec codec) noexcept {
    switch (codec) {
    case BytesCodec::Blosc:
        return "blosc";
    case BytesCodec::Zstd:
        return "zstd";
    case BytesCodec::Zlib:
        return "zlib";
    case BytesCodec::Gzip:
        return "gzip";
    case BytesCodec::Crc32c:
        return "crc32c";
    }
    return "?";
}

std::vector<std::uint8_t> decodeBytes(BytesCodec codec, std::span<const std::uint8_t> input,
                                      std::size_t capacity, const std::string& file,
                                      const std::string& where) {
    switch (codec) {
    case BytesCodec::Blosc:
        return decodeBlosc(input, capacity, file, where);
    case BytesCodec::Zstd:
        return decodeZstd(input, capacity, file, where);
    case BytesCodec::Zlib:
        return decodeDeflate(input, capacity, false, file, where);
    case BytesCodec::Gzip:
        return decodeDeflate(input, capacity, true, file, where);
    case BytesCodec::Crc32c:
        return checkCrc32c(input, file, where);
    }
    throw DataFileError(file, where, "unknown codec");
}

std::uint32_t crc32c(std::span<const std::uint8_t> bytes) noexcept {
    std::uint32_t crc = 0xFFFFFFFFu;
    for (const std::uint8_t byte : bytes) {
        crc = CRC32C_TABLE[(crc ^ byte) & 0xFFu] ^ (crc >> 8);
    }
    return crc ^ 0xFFFFFFFFu;
}

} // namespace marion::detail::zarr
