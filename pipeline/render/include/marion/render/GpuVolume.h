#pragma once
// The GPU copy of a Volume in one context: a 3D texture (R8, R16 or R32F as
// the voxels are stored) whose samples are the intensities normalised to
// 0..1 of the volume's value range, with trilinear filtering and clamping to
// the edge, so a ray caster reads normalised intensity straight from it.

#include <marion/data/Volume.h>
#include <marion/gl/GlObject.h>
#include <marion/gl/ResourceManager.h>

#include <glm/vec3.hpp>

#include <cstddef>
#include <string>

namespace marion {

class MARION_EXPORT GpuVolume final : public GpuResource {
public:
    // Uploads `volume` into a new 3D texture in the current context, a slab
    // of slices at a time from its paged voxels. Throws GlError when a
    // dimension exceeds GL_MAX_3D_TEXTURE_SIZE or the driver cannot allocate
    // the texture.
    explicit GpuVolume(const Volume& volume);

    // Throws GlError, naming the volume `name` and the limit, unless every
    // dimension of `dims` is at most `maxTextureSize` (GL_MAX_3D_TEXTURE_SIZE).
    static void checkTextureLimit(glm::ivec3 dims, int maxTextureSize, const std::string& name);

    // The value range mapped to 0..1: the finite voxel values' minimum and
    // maximum; a constant volume of value c maps [min(0, c), max(0, c)] (so a
    // constant non-zero volume reads 1 and an all-zero one 0).
    [[nodiscard]] static ValueRange normalisationRange(const Volume& volume) noexcept;

    // The 3D texture; normalised intensity in the red channel.
    [[nodiscard]] const gl::Texture& texture() const noexcept { return mTexture; }
    // The original values stored as 0 and 1.
    [[nodiscard]] ValueRange valueRange() const noexcept { return mRange; }
    [[nodiscard]] VoxelType type() const noexcept { return mType; }
    [[nodiscard]] glm::ivec3 dims() const noexcept { return mDims; }
    [[nodiscard]] glm::vec3 voxelSizeUm() const noexcept { return mVoxelSizeUm; }
    // The box the texture covers, in µm: the voxel centres' box grown by half
    // a voxel on every side.
    [[nodiscard]] glm::vec3 boxMinUm() const noexcept { return mBoxMinUm; }
    [[nodiscard]] glm::vec3 boxMaxUm() const noexcept { return mBoxMaxUm; }
    // Bytes of texture storage.
    [[nodiscard]] std::size_t byteSize() const noexcept { return mByteSize; }

private:
    gl::Texture mTexture{gl::NoCreate};
    ValueRange mRange;
    VoxelType mType;
    glm::ivec3 mDims;
    glm::vec3 mVoxelSizeUm;
    glm::vec3 mBoxMinUm;
    glm::vec3 mBoxMaxUm;
    std::size_t mByteSize = 0;
};

} // namespace marion
