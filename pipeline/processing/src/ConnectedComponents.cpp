#include <marion/processing/ConnectedComponents.h>

#include <algorithm>
#include <array>
#include <numeric>

namespace marion {
namespace {

class UnionFind {
public:
    std::uint32_t make() {
        mParent.push_back(static_cast<std::uint32_t>(mParent.size()));
        return mParent.back();
    }
    std::uint32_t find(std::uint32_t x) {
        while (mParent[x] != x) {
            mParent[x] = mParent[mParent[x]]; // path halving
            x = mParent[x];
        }
        return x;
    }
    void unite(std::uint32_t a, std::uint32_t b) {
        a = find(a);
        b = find(b);
        if (a != b) {
            // The smaller root wins, so labels follow raster order.
            mParent[std::max(a, b)] = std::min(a, b);
        }
    }
    [[nodiscard]] std::size_t size() const noexcept { return mParent.size(); }

private:
    std::vector<std::uint32_t> mParent;
};

// Offsets of the neighbours already visited in raster order.
std::vector<glm::ivec3> previousNeighbours(Connectivity connectivity) {
    if (connectivity == Connectivity::Face6) {
        return {{-1, 0, 0}, {0, -1, 0}, {0, 0, -1}};
    }
    std::vector<glm::ivec3> offsets;
    for (int dz = -1; dz <= 0; ++dz) {
        for (int dy = -1; dy <= 1; ++dy) {
            for (int dx = -1; dx <= 1; ++dx) {
                if (dz < 0 || dy < 0 || (dy == 0 && dx < 0)) {
                    offsets.push_back({dx, dy, dz});
                }
            }
        }
    }
    return offsets;
}

} // namespace

ComponentLabels labelComponents(const Volume& mask, Connectivity connectivity) {
    ComponentLabels result;
    const glm::ivec3 dims = mask.dims();
    result.dims = dims;
    result.labels.resize(mask.voxelCount(), 0);
    const auto neighbours = previousNeighbours(connectivity);
    UnionFind sets;
    sets.make(); // provisional label 0 = background

    mask.visit([&](const auto& voxels) {
        for (int z = 0; z < dims.z; ++z) {
            for (int y = 0; y < dims.y; ++y) {
                for (int x = 0; x < dims.x; ++x) {
                    const std::size_t i = mask.index(x, y, z);
                    if (voxels[i] == 0) {
                        continue;
                    }
                    std::uint32_t label = 0;
                    for (const glm::ivec3& d : neighbours) {
                        const int nx = x + d.x;
                        const int ny = y + d.y;
                        const int nz = z + d.z;
                        if (!mask.contains(nx, ny, nz)) {
                            continue;
                        }
                        const std::uint32_t other = result.labels[mask.index(nx, ny, nz)];
                        if (other == 0) {
                            continue;
                        }
                        if (label == 0) {
                            label = other;
                        } else if (label != other) {
                            sets.unite(label, other);
                        }
                    }
                    result.labels[i] = label != 0 ? label : sets.make();
                }
            }
        }
    });

    // Resolve provisional labels to compact ones in order of first appearance.
    std::vector<std::uint32_t> compact(sets.size(), 0);
    std::uint32_t next = 0;
    for (std::size_t p = 1; p < sets.size(); ++p) {
        const std::uint32_t root = sets.find(static_cast<std::uint32_t>(p));
        if (root == p) {
            compact[p] = ++next;
        }
    }
    result.sizes.assign(static_cast<std::size_t>(next) + 1, 0);
    result.labels.forEachBlock([&](std::span<std::uint32_t> block, std::size_t) {
        for (std::uint32_t& label : block) {
            label = label == 0 ? 0 : compact[sets.find(label)];
            ++result.sizes[label];
        }
    });
    return result;
}

namespace {
template <class Keep>
Volume maskOf(const Volume& like, const ComponentLabels& components, Keep keep) {
    Volume out(like.dims(), VoxelType::UInt8, like.voxelSizeUm(), like.originUm());
    out.setName(like.name());
    auto& voxels = out.voxels<std::uint8_t>();
    components.labels.forEachBlock([&](std::span<const std::uint32_t> block, std::size_t first) {
        for (std::size_t i = 0; i < block.size(); ++i) {
            voxels[first + i] = block[i] != 0 && keep(block[i]) ? 1 : 0;
        }
    });
    return out;
}
} // namespace

Volume removeSmallComponents(const Volume& mask, std::size_t minVoxels, Connectivity connectivity) {
    const ComponentLabels components = labelComponents(mask, connectivity);
    return maskOf(mask, components,
                  [&](std::uint32_t label) { return components.sizes[label] >= minVoxels; });
}

Volume keepLargestComponent(const Volume& mask, Connectivity connectivity) {
    const ComponentLabels components = labelComponents(mask, connectivity);
    std::uint32_t largest = 0;
    for (std::size_t label = 1; label < components.sizes.size(); ++label) {
        if (components.sizes[label] > components.sizes[largest] || largest == 0) {
            largest = static_cast<std::uint32_t>(label);
        }
    }
    return maskOf(mask, components, [largest](std::uint32_t label) { return label == largest; });
}

} // namespace marion
