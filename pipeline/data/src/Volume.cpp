#include <marion/core/Error.h>
#include <marion/data/Volume.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace marion {
namespace {

template <class T> PagedArray<T> zeroed(std::size_t count) {
    PagedArray<T> voxels;
    voxels.resize(count, T{0});
    return voxels;
}

bool finitePositive(glm::vec3 v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z) && v.x > 0.0f &&
           v.y > 0.0f && v.z > 0.0f;
}

} // namespace

const char* voxelTypeName(VoxelType type) noexcept {
    switch (type) {
    case VoxelType::UInt8:
        return "uint8";
    case VoxelType::UInt16:
        return "uint16";
    case VoxelType::Float32:
        return "float32";
    }
    return "?";
}

Volume::Volume(glm::ivec3 dims, VoxelType type, glm::vec3 voxelSizeUm, glm::vec3 originUm)
    : mDims(dims)
    , mVoxelSizeUm(voxelSizeUm)
    , mOriginUm(originUm) {
    const std::string shape =
        std::to_string(dims.x) + "x" + std::to_string(dims.y) + "x" + std::to_string(dims.z);
    if (dims.x <= 0 || dims.y <= 0 || dims.z <= 0) {
        throw DataError("volume of " + shape + " voxels has an empty dimension");
    }
    if (std::int64_t{dims.x} * dims.y * dims.z > MAX_VOXELS) {
        throw DataError("volume of " + shape + " voxels exceeds the limit of " +
                        std::to_string(MAX_VOXELS) + " voxels");
    }
    if (!finitePositive(voxelSizeUm)) {
        throw DataError("volume voxel size must be finite and positive in every axis");
    }
    const std::size_t count = voxelCount();
    switch (type) {
    case VoxelType::UInt8:
        mVoxels = zeroed<std::uint8_t>(count);
        break;
    case VoxelType::UInt16:
        mVoxels = zeroed<std::uint16_t>(count);
        break;
    case VoxelType::Float32:
        mVoxels = zeroed<float>(count);
        break;
    }
}

std::size_t Volume::voxelCount() const noexcept {
    return static_cast<std::size_t>(mDims.x) * static_cast<std::size_t>(mDims.y) *
           static_cast<std::size_t>(mDims.z);
}

VoxelType Volume::type() const noexcept {
    return visit([](const auto& voxels) {
        return VoxelTypeOf<typename std::decay_t<decltype(voxels)>::value_type>::value;
    });
}

glm::vec3 Volume::sizeUm() const noexcept {
    return glm::vec3(mDims) * mVoxelSizeUm;
}

std::size_t Volume::byteSize() const noexcept {
    return visit([](const auto& voxels) { return voxels.byteSize(); });
}

void Volume::setVoxelSizeUm(glm::vec3 size) {
    if (!finitePositive(size)) {
        throw DataError("volume voxel size must be finite and positive in every axis");
    }
    mVoxelSizeUm = size;
}

std::optional<glm::ivec3> Volume::voxelAt(glm::vec3 positionUm) const noexcept {
    glm::ivec3 voxel(0);
    for (int a = 0; a < 3; ++a) {
        // In double, and compared before the conversion: a far or non-finite
        // position must not reach int.
        const double index =
            std::round((double(positionUm[a]) - double(mOriginUm[a])) / double(mVoxelSizeUm[a]));
        if (!(index >= 0.0 && index < double(mDims[a]))) {
            return std::nullopt;
        }
        voxel[a] = static_cast<int>(index);
    }
    return voxel;
}

float Volume::valueAt(int x, int y, int z) const noexcept {
    const std::size_t i = index(x, y, z);
    return visit([i](const auto& voxels) { return static_cast<float>(voxels[i]); });
}

ValueRange Volume::valueRange() const noexcept {
    return visit([](const auto& voxels) {
        using T = typename std::decay_t<decltype(voxels)>::value_type;
        T low = std::numeric_limits<T>::max();
        T high = std::numeric_limits<T>::lowest();
        voxels.forEachBlock([&](auto block, std::size_t) {
            const auto [lo, hi] = std::minmax_element(block.begin(), block.end());
            low = std::min(low, *lo);
            high = std::max(high, *hi);
        });
        return ValueRange{static_cast<double>(low), static_cast<double>(high)};
    });
}

Volume Volume::toFloat() const {
    Volume out(mDims, VoxelType::Float32, mVoxelSizeUm, mOriginUm);
    out.setName(mName);
    auto& target = out.voxels<float>();
    visit([&target](const auto& voxels) {
        voxels.forEachBlock([&target](auto block, std::size_t first) {
            for (std::size_t i = 0; i < block.size(); ++i) {
                target[first + i] = static_cast<float>(block[i]);
            }
        });
    });
    return out;
}

} // namespace marion
