#pragma once
// Content hashes for the processed-data cache: XXH3-128 (xxHash), fast
// enough to hash a 300 MB stack in a fraction of a second.

#include <marion/core/Export.h>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>

namespace marion {

class MARION_EXPORT ContentHash {
public:
    ContentHash();
    ~ContentHash();
    ContentHash(const ContentHash&) = delete;
    ContentHash& operator=(const ContentHash&) = delete;
    ContentHash(ContentHash&&) noexcept;
    ContentHash& operator=(ContentHash&&) noexcept;

    // Adds bytes; a string is added with its length first, so "ab"+"c" and
    // "a"+"bc" hash differently.
    ContentHash& add(std::span<const std::uint8_t> bytes);
    ContentHash& add(std::string_view text);
    // Adds the bytes of a file, streamed; throws IoError naming the path.
    ContentHash& addFile(const std::filesystem::path& file);
    // The 128-bit digest as 32 lower-case hex digits.
    [[nodiscard]] std::string hex() const;

private:
    void* mState;
};

// XXH3-64 of `bytes`: the checksum of cache entries.
[[nodiscard]] MARION_EXPORT std::uint64_t checksum64(std::span<const std::uint8_t> bytes) noexcept;

} // namespace marion
