#pragma once
// The byte codecs of Zarr chunks (ZarrReader.cpp) on Debian's libraries:
// c-blosc 1 (its lz4, zstd, blosclz and zlib inner codecs and shuffles),
// libzstd and zlib (zlib and gzip streams), and CRC-32C for the checksums of
// Zarr v3 shard indexes. No C++ Zarr library is packaged in Debian 12.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace marion::detail::zarr {

enum class BytesCodec : std::uint8_t { Blosc, Zstd, Zlib, Gzip, Crc32c };

// "blosc", "zstd", "zlib", "gzip" or "crc32c".
[[nodiscard]] const char* bytesCodecName(BytesCodec codec) noexcept;

// The bytes `input` decodes to through `codec`, at most `capacity` of them
// (the chunk's size: no codec is allowed to expand past it, so a corrupt
// header never makes the reader allocate more). Throws
// DataFileError(file, where, why) for data the codec rejects, a failed
// checksum, or output beyond `capacity`.
[[nodiscard]] std::vector<std::uint8_t> decodeBytes(BytesCodec codec,
                                                    std::span<const std::uint8_t> input,
                                                    std::size_t capacity, const std::string& file,
                                                    const std::string& where);

// CRC-32C (Castagnoli), as Zarr v3's crc32c codec and iSCSI compute it.
[[nodiscard]] std::uint32_t crc32c(std::span<const std::uint8_t> bytes) noexcept;

} // namespace marion::detail::zarr
