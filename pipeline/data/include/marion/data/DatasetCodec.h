#pragma once
// A compact binary encoding of processed datasets (little-endian, written
// block by block from paged memory): the payload of processed-data cache
// entries. Decoding checks every count against the bytes present.

#include <marion/core/Export.h>
#include <marion/data/FibreSet.h>
#include <marion/data/Mesh.h>
#include <marion/data/Volume.h>

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace marion {

[[nodiscard]] MARION_EXPORT std::vector<std::uint8_t> encodeMesh(const Mesh& mesh);
[[nodiscard]] MARION_EXPORT std::vector<std::uint8_t> encodeFibres(const FibreSet& fibres);
[[nodiscard]] MARION_EXPORT std::vector<std::uint8_t> encodeVolume(const Volume& volume);

// Decoders throw DataFileError(source, "byte N", why) for truncated or
// inconsistent data and DataError for values that break a dataset's
// invariants (non-finite points, indices out of range).
[[nodiscard]] MARION_EXPORT Mesh decodeMesh(std::span<const std::uint8_t> bytes,
                                            const std::string& source);
[[nodiscard]] MARION_EXPORT FibreSet decodeFibres(std::span<const std::uint8_t> bytes,
                                                  const std::string& source);
[[nodiscard]] MARION_EXPORT Volume decodeVolume(std::span<const std::uint8_t> bytes,
                                                const std::string& source);

} // namespace marion
