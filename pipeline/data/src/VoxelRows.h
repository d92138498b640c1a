#pragma once
// Copying decoded image rows into a volume's paged voxels: the loaders decode
// a strip, tile or slice at a time and write each row where it belongs, so a
// whole file is never held decoded and no contiguous volume is ever needed.

#include <marion/data/Volume.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>

namespace marion::detail {

// How decoded samples are stored (the loaders' source types).
enum class SampleKind : std::uint8_t { UInt8, UInt16, Int8, Int16, Float32 };

[[nodiscard]] constexpr int bytesPerSample(SampleKind kind) noexcept {
    switch (kind) {
    case SampleKind::UInt8:
    case SampleKind::Int8:
        return 1;
    case SampleKind::UInt16:
    case SampleKind::Int16:
        return 2;
    case SampleKind::Float32:
        return 4;
    }
    return 1;
}

// The voxel type a sample kind is read as: signed integers become Float32,
// which holds every int8 and int16 value exactly.
[[nodiscard]] constexpr VoxelType voxelTypeOf(SampleKind kind) noexcept {
    switch (kind) {
    case SampleKind::UInt8:
        return VoxelType::UInt8;
    case SampleKind::UInt16:
        return VoxelType::UInt16;
    case SampleKind::Int8:
    case SampleKind::Int16:
    case SampleKind::Float32:
        return VoxelType::Float32;
    }
    return VoxelType::UInt8;
}

inline constexpr std::size_t NO_BAD_SAMPLE = std::numeric_limits<std::size_t>::max();

// Writes `count` samples of type S, `stride` samples apart from `source`
// (native byte order, any alignment), to voxels [first, first + count).
// Returns the position in the row of the first NaN or infinite value (which
// is still written), or NO_BAD_SAMPLE.
template <class S, class T>
std::size_t writeRow(const std::uint8_t* source, std::size_t stride, std::size_t count,
                     PagedArray<T>& voxels, std::size_t first) noexcept {
    const std::size_t perBlock = voxels.elementsPerBlock();
    std::size_t bad = NO_BAD_SAMPLE;
    std::size_t done = 0;
    while (done < count) {
        const std::size_t at = first + done;
        const std::size_t offset = at % perBlock;
        const std::size_t n = std::min(perBlock - offset, count - done);
        T* out = voxels.block(at / perBlock).data() + offset;
        const std::uint8_t* in = source + done * stride * sizeof(S);
        if constexpr (std::is_same_v<S, T>) {
            if (stride == 1) {
                std::memcpy(out, in, n * sizeof(T));
            } else {
                for (std::size_t i = 0; i < n; ++i) {
                    std::memcpy(out + i, in + i * stride * sizeof(S), sizeof(S));
                }
            }
        } else {
            for (std::size_t i = 0; i < n; ++i) {
                S value;
                std::memcpy(&value, in + i * stride * sizeof(S), sizeof(S));
                out[i] = static_cast<T>(value);
            }
        }
        if constexpr (std::is_floating_point_v<S>) {
            for (std::size_t i = 0; i < n && bad == NO_BAD_SAMPLE; ++i) {
                if (!std::isfinite(out[i])) {
                    bad = done + i;
                }
            }
        }
        done += n;
    }
    return bad;
}

// writeRow for a volume whose voxel type is voxelTypeOf(kind).
using RowWriter = std::size_t (*)(const std::uint8_t* source, std::size_t stride, std::size_t count,
                                  Volume& volume, std::size_t first);

template <class S, class T>
std::size_t writeVolumeRow(const std::uint8_t* source, std::size_t stride, std::size_t count,
                           Volume& volume, std::size_t first) {
    return writeRow<S, T>(source, stride, count, volume.voxels<T>(), first);
}

[[nodiscard]] constexpr RowWriter rowWriter(SampleKind kind) noexcept {
    switch (kind) {
    case SampleKind::UInt8:
        return &writeVolumeRow<std::uint8_t, std::uint8_t>;
    case SampleKind::UInt16:
        return &writeVolumeRow<std::uint16_t, std::uint16_t>;
    case SampleKind::Int8:
        return &writeVolumeRow<std::int8_t, float>;
    case SampleKind::Int16:
        return &writeVolumeRow<std::int16_t, float>;
    case SampleKind::Float32:
        return &writeVolumeRow<float, float>;
    }
    return nullptr;
}

} // namespace marion::detail
