#include <marion/core/ContentHash.h>
#include <marion/core/Error.h>

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <utility>
#include <xxhash.h>

namespace marion {

ContentHash::ContentHash()
    : mState(XXH3_createState()) {
    if (mState == nullptr) {
        throw Error("cannot allocate an XXH3 hash state");
    }
    XXH3_128bits_reset(static_cast<XXH3_state_t*>(mState));
}

ContentHash::~ContentHash() {
    if (mState != nullptr) {
        XXH3_freeState(static_cast<XXH3_state_t*>(mState));
    }
}

ContentHash::ContentHash(ContentHash&& other) noexcept
    : mState(std::exchange(other.mState, nullptr)) {}

ContentHash& ContentHash::operator=(ContentHash&& other) noexcept {
    std::swap(mState, other.mState);
    return *this;
}

ContentHash& ContentHash::add(std::span<const std::uint8_t> bytes) {
    XXH3_128bits_update(static_cast<XXH3_state_t*>(mState), bytes.data(), bytes.size());
    return *this;
}

ContentHash& ContentHash::add(std::string_view text) {
    const std::uint64_t length = text.size();
    XXH3_128bits_update(static_cast<XXH3_state_t*>(mState), &length, sizeof length);
    XXH3_128bits_update(static_cast<XXH3_state_t*>(mState), text.data(), text.size());
    return *this;
}

ContentHash& ContentHash::addFile(const std::filesystem::path& file) {
    std::FILE* in = std::fopen(file.c_str(), "rb");
    if (in == nullptr) {
        throw IoError("cannot open " + file.string() + ": " + std::strerror(errno));
    }
    std::array<char, 1 << 16> buffer{};
    std::size_t read = 0;
    while ((read = std::fread(buffer.data(), 1, buffer.size(), in)) > 0) {
        XXH3_128bits_update(static_cast<XXH3_state_t*>(mState), buffer.data(), read);
    }
    const bool failed = std::ferror(in) != 0;
    std::fclose(in);
    if (failed) {
        throw IoError("cannot read " + file.string());
    }
    return *this;
}

std::string ContentHash::hex() const {
    const XXH128_hash_t digest = XXH3_128bits_digest(static_cast<XXH3_state_t*>(mState));
    std::array<char, 33> text{};
    std::snprintf(text.data(), text.size(), "%016llx%016llx",
                  static_cast<unsigned long long>(digest.high64),
                  static_cast<unsigned long long>(digest.low64));
    return text.data();
}

std::uint64_t checksum64(std::span<const std::uint8_t> bytes) noexcept {
    return XXH3_64bits(bytes.data(), bytes.size());
}

} // namespace marion
