#pragma once
// A scalar volume: one channel of a microscopy z-stack, a mask or a
// processed field. Voxels are stored x fastest, then y, then z, in paged
// memory; positions are in micrometres: voxel (i, j, k) has its centre at
// origin + (i, j, k) * voxelSize.

#include <marion/core/Export.h>
#include <marion/data/PagedArray.h>

#include <glm/vec3.hpp>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>

namespace marion {

enum class VoxelType : std::uint8_t { UInt8, UInt16, Float32 };

// "uint8", "uint16" or "float32".
[[nodiscard]] MARION_EXPORT const char* voxelTypeName(VoxelType type) noexcept;

template <class T> struct VoxelTypeOf;
template <> struct VoxelTypeOf<std::uint8_t> {
    static constexpr VoxelType value = VoxelType::UInt8;
};
template <> struct VoxelTypeOf<std::uint16_t> {
    static constexpr VoxelType value = VoxelType::UInt16;
};
template <> struct VoxelTypeOf<float> { static constexpr VoxelType value = VoxelType::Float32; };

struct ValueRange {
    double min = 0.0;
    double max = 0.0;
};

class MARION_EXPORT Volume {
public:
    // The most voxels one volume may hold (2^32): far above any stack Marion
    // processes, and a bound a corrupt header cannot exceed.
    static constexpr std::int64_t MAX_VOXELS = std::int64_t{1} << 32;

    // A zero-filled volume. Throws DataError for a non-positive dimension, a
    // voxel count above MAX_VOXELS, or a voxel size that is not finite and
    // positive.
    Volume(glm::ivec3 dims, VoxelType type, glm::vec3 voxelSizeUm = glm::vec3(1.0f),
           glm::vec3 originUm = glm::vec3(0.0f));

    [[nodiscard]] glm::ivec3 dims() const noexcept { return mDims; }
    [[nodiscard]] std::size_t voxelCount() const noexcept;
    [[nodiscard]] VoxelType type() const noexcept;
    [[nodiscard]] glm::vec3 voxelSizeUm() const noexcept { return mVoxelSizeUm; }
    [[nodiscard]] glm::vec3 originUm() const noexcept { return mOriginUm; }
    // Extent of the voxel centres' box plus one voxel: the physical size.
    [[nodiscard]] glm::vec3 sizeUm() const noexcept;
    [[nodiscard]] const std::string& name() const noexcept { return mName; }
    [[nodiscard]] std::size_t byteSize() const noexcept;

    // Throws DataError unless every component is finite and positive.
    void setVoxelSizeUm(glm::vec3 size);
    void setOriginUm(glm::vec3 origin) noexcept { mOriginUm = origin; }
    void setName(std::string name) { mName = std::move(name); }

    // Linear index of voxel (x, y, z); no bounds check.
    [[nodiscard]] std::size_t index(int x, int y, int z) const noexcept {
        return static_cast<std::size_t>(x) +
               static_cast<std::size_t>(mDims.x) *
                   (static_cast<std::size_t>(y) +
                    static_cast<std::size_t>(mDims.y) * static_cast<std::size_t>(z));
    }
    [[nodiscard]] bool contains(int x, int y, int z) const noexcept {
        return x >= 0 && y >= 0 && z >= 0 && x < mDims.x && y < mDims.y && z < mDims.z;
    }
    // The voxel whose centre is nearest `positionUm`, or nullopt when that
    // lies outside the volume or a coordinate is not finite.
    [[nodiscard]] MARION_EXPORT std::optional<glm::ivec3>
    voxelAt(glm::vec3 positionUm) const noexcept;

    // The voxels as T; aborts when T is not the volume's type.
    template <class T> [[nodiscard]] PagedArray<T>& voxels() noexcept {
        MARION_ASSERT(std::holds_alternative<PagedArray<T>>(mVoxels),
                      "Volume::voxels(): asked for another voxel type than stored");
        return std::get<PagedArray<T>>(mVoxels);
    }
    template <class T> [[nodiscard]] const PagedArray<T>& voxels() const noexcept {
        MARION_ASSERT(std::holds_alternative<PagedArray<T>>(mVoxels),
                      "Volume::voxels(): asked for another voxel type than stored");
        return std::get<PagedArray<T>>(mVoxels);
    }
    // Calls f(PagedArray<T>&) with the stored voxel array, whatever T is.
    template <class F> decltype(auto) visit(F&& f) {
        return std::visit(std::forward<F>(f), mVoxels);
    }
    template <class F> decltype(auto) visit(F&& f) const {
        return std::visit(std::forward<F>(f), mVoxels);
    }

    // Voxel (x, y, z) as a float, whatever the type; no bounds check.
    [[nodiscard]] float valueAt(int x, int y, int z) const noexcept;
    // Smallest and largest voxel value.
    [[nodiscard]] ValueRange valueRange() const noexcept;
    // A Float32 copy with the same geometry and name.
    [[nodiscard]] Volume toFloat() const;

private:
    glm::ivec3 mDims;
    glm::vec3 mVoxelSizeUm;
    glm::vec3 mOriginUm;
    std::string mName;
    std::variant<PagedArray<std::uint8_t>, PagedArray<std::uint16_t>, PagedArray<float>> mVoxels;
};

} // namespace marion
