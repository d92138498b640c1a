#pragma once
// Connected components of a mask, and the clean-up they enable: removing
// specks of noise below a size, keeping the largest body (a cell, a nucleus).

#include <marion/core/Export.h>
#include <marion/data/PagedArray.h>
#include <marion/data/Volume.h>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace marion {

// Which voxels touch: sharing a face (6 neighbours) or any corner (26).
enum class Connectivity : std::uint8_t { Face6, Full26 };

struct ComponentLabels {
    glm::ivec3 dims{0};
    PagedArray<std::uint32_t> labels; // 0 = background, 1..count = components
    std::vector<std::size_t> sizes;   // sizes[label] in voxels; sizes[0] = background
    [[nodiscard]] std::size_t count() const noexcept {
        return sizes.empty() ? 0 : sizes.size() - 1;
    }
};

// Labels the non-zero voxels of `mask` (any voxel type) by connectivity, in
// raster order of each component's first voxel.
[[nodiscard]] MARION_EXPORT ComponentLabels labelComponents(const Volume& mask,
                                                            Connectivity connectivity);

// A UInt8 mask without the components smaller than `minVoxels`.
[[nodiscard]] MARION_EXPORT Volume removeSmallComponents(const Volume& mask, std::size_t minVoxels,
                                                         Connectivity connectivity);

// A UInt8 mask of the largest component only (empty when the mask is).
[[nodiscard]] MARION_EXPORT Volume keepLargestComponent(const Volume& mask,
                                                        Connectivity connectivity);

} // namespace marion
