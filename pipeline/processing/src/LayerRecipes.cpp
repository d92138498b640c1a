#include "LayerRecipes.h"

#include <marion/processing/ConnectedComponents.h>
#include <marion/processing/FibreProcessing.h>
#include <marion/processing/Gaussian.h>
#include <marion/processing/MeshMeasures.h>
#include <marion/processing/MeshOrder.h>
#include <marion/processing/MeshSimplification.h>
#include <marion/processing/MeshSmoothing.h>
#include <marion/processing/Skeleton.h>
#include <marion/processing/Threshold.h>
#include <marion/processing/Tubeness.h>

#include <glm/common.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace marion::detail {

using Clock = std::chrono::steady_clock;

bool fromVolume(const LayerSource& source) {
    return source.kind == SourceKind::Volume || source.kind == SourceKind::Slices ||
           source.kind == SourceKind::Memory;
}

// Voxels in `um3` at the volume's voxel size, at least one.
std::size_t voxelsIn(float um3, const Volume& volume) {
    const glm::vec3 v = volume.voxelSizeUm();
    return std::max<std::size_t>(
        1, static_cast<std::size_t>(
               std::ceil(static_cast<double>(um3) / (double(v.x) * double(v.y) * double(v.z)))));
}

double threshold(const Recipe& recipe, const Volume& volume) {
    return recipe.threshold ? *recipe.threshold : otsuThreshold(volume);
}

// The mask a layer's recipe thresholds its volume into, before any selection:
// what "seeds" split another layer with.
Volume thresholdedMask(const Volume& volume, const LayerSpec& layer) {
    const Recipe& recipe = layer.recipe;
    const bool fibres = layer.kind == LayerKind::Fibres;
    std::optional<Volume> field;
    if (fibres) {
        field = gaussianBlur(volume, recipe.smoothingUm);
    }
    const Volume& source = field ? *field : volume;
    Volume mask = binarize(source, threshold(recipe, source));
    if (recipe.minComponentUm3 > 0.0f) {
        mask = removeSmallComponents(mask, voxelsIn(recipe.minComponentUm3, mask),
                                     fibres ? Connectivity::Full26 : Connectivity::Face6);
    }
    return mask;
}

// The non-zero box of `mask` grown by `marginUm` plus two voxels on every
// side (within the stack), as its own volume placed where it was; the mask
// itself when the box is most of it. A mask with no voxel on stays as is.
Volume cropToContent(const Volume& mask, float marginUm) {
    const glm::ivec3 d = mask.dims();
    glm::ivec3 lo(d), hi(-1);
    for (int z = 0; z < d.z; ++z) {
        for (int y = 0; y < d.y; ++y) {
            for (int x = 0; x < d.x; ++x) {
                if (mask.valueAt(x, y, z) != 0.0f) {
                    lo = glm::min(lo, glm::ivec3(x, y, z));
                    hi = glm::max(hi, glm::ivec3(x, y, z));
                }
            }
        }
    }
    if (hi.x < 0) {
        return mask;
    }
    const glm::ivec3 grow = glm::ivec3(glm::ceil(glm::vec3(marginUm) / mask.voxelSizeUm())) + 2;
    lo = glm::max(lo - grow, glm::ivec3(0));
    hi = glm::min(hi + grow, d - 1);
    const glm::ivec3 dims = hi - lo + 1;
    if (double(dims.x) * dims.y * dims.z > 0.7 * double(mask.voxelCount())) {
        return mask;
    }
    Volume out(dims, mask.type(), mask.voxelSizeUm(),
               mask.originUm() + glm::vec3(lo) * mask.voxelSizeUm());
    out.setName(mask.name());
    const auto& src = mask.voxels<std::uint8_t>();
    auto& dst = out.voxels<std::uint8_t>();
    for (int z = 0; z < dims.z; ++z) {
        for (int y = 0; y < dims.y; ++y) {
            for (int x = 0; x < dims.x; ++x) {
                dst[out.index(x, y, z)] = src[mask.index(x + lo.x, y + lo.y, z + lo.z)];
            }
        }
    }
    return out;
}

// `mask` sampled at the voxel centres of `like` (nearest voxel), or itself
// when both share a grid.
Volume onGridOf(const Volume& mask, const Volume& like) {
    if (mask.dims() == like.dims() && mask.voxelSizeUm() == like.voxelSizeUm() &&
        mask.originUm() == like.originUm()) {
        return mask;
    }
    Volume out(like.dims(), VoxelType::UInt8, like.voxelSizeUm(), like.originUm());
    PagedArray<std::uint8_t>& o = out.voxels<std::uint8_t>();
    const glm::ivec3 d = like.dims();
    for (int z = 0; z < d.z; ++z) {
        for (int y = 0; y < d.y; ++y) {
            for (int x = 0; x < d.x; ++x) {
                const glm::vec3 p = like.originUm() + glm::vec3(x, y, z) * like.voxelSizeUm();
                const std::optional<glm::ivec3> v = mask.voxelAt(p);
                o[out.index(x, y, z)] = v && mask.valueAt(v->x, v->y, v->z) != 0.0f ? 1 : 0;
            }
        }
    }
    return out;
}

// The centroid of a processed layer: of the solid a surface encloses, of a
// fibre set's points, of a volume's intensity.
std::optional<glm::vec3> centroidOf(const CellLayer& layer) {
    if (layer.mesh && layer.mesh->triangleCount() > 0) {
        return solidCentroid(*layer.mesh);
    }
    if (layer.fibres && layer.fibres->vertexCount() > 0) {
        glm::dvec3 sum(0.0);
        layer.fibres->points().forEachBlock([&](std::span<const glm::vec3> block, std::size_t) {
            for (const glm::vec3& p : block) {
                sum += glm::dvec3(p);
            }
        });
        return glm::vec3(sum / double(layer.fibres->vertexCount()));
    }
    if (layer.volume) {
        const Volume& v = *layer.volume;
        glm::dvec3 sum(0.0);
        double weight = 0.0;
        const glm::ivec3 d = v.dims();
        for (int z = 0; z < d.z; ++z) {
            for (int y = 0; y < d.y; ++y) {
                for (int x = 0; x < d.x; ++x) {
                    const double w = double(std::max(0.0f, v.valueAt(x, y, z)));
                    sum += w * glm::dvec3(x, y, z);
                    weight += w;
                }
            }
        }
        if (weight > 0.0) {
            return v.originUm() + glm::vec3(sum / weight) * v.voxelSizeUm();
        }
    }
    return std::nullopt;
}

void finishSurface(Mesh& mesh, const Recipe& recipe) {
    if (mesh.normals.empty() && mesh.triangleCount() > 0) {
        computeVertexNormals(mesh);
    }
    if (recipe.surfaceSmoothingIterations > 0 && mesh.triangleCount() > 0) {
        taubinSmooth(mesh, recipe.surfaceSmoothingIterations);
    }
    if (recipe.targetTriangles > 0 && mesh.triangleCount() > recipe.targetTriangles) {
        mesh = simplifyMesh(mesh, recipe.targetTriangles);
    }
    // Last, as it changes no triangle: the order the GPU draws them in
    // fastest (a third fewer vertex-shader runs, bench/README.md).
    optimizeVertexOrder(mesh);
}

FibreSet fibresFromVolume(const Volume& volume, const Recipe& recipe, const std::string& name) {
    const Volume field = gaussianBlur(volume, recipe.smoothingUm);
    Volume mask = binarize(field, threshold(recipe, field));
    const std::size_t minVoxels = voxelsIn(recipe.minComponentUm3, mask);
    if (recipe.minComponentUm3 > 0.0f) {
        mask = removeSmallComponents(mask, minVoxels, Connectivity::Full26);
    }
    if (recipe.tubenessUm > 0.0f) {
        // Plates and blobs are not tubes: only the mask near line-like
        // voxels goes on to thinning (reach: the tube's rim and junctions).
        const auto start = Clock::now();
        const std::size_t before = countNonZero(mask);
        const Volume tubes = tubeness(field, recipe.tubenessUm, &mask);
        mask = keepTubes(mask, tubes, recipe.tubenessMin, 2.0f * recipe.tubenessUm, minVoxels);
        if (recipe.minComponentUm3 > 0.0f) {
            mask = removeSmallComponents(mask, minVoxels, Connectivity::Full26);
        }
        spdlog::info("layer \"{}\": tubeness at {} µm kept {} of {} mask voxels in {:.2f} s", name,
                     recipe.tubenessUm, countNonZero(mask), before,
                     std::chrono::duration<double>(Clock::now() - start).count());
    }
    return traceSkeleton(skeletonize(mask), {.minSpurLengthUm = recipe.minSpurUm});
}

FibreSet finishFibres(const FibreSet& fibres, const Recipe& recipe) {
    FibreSet out = removeShortFibres(fibres, recipe.minLengthUm);
    if (recipe.upsampleUm > 0.0f) {
        out = resampleFibres(out, recipe.upsampleUm);
    }
    return smoothFibres(out, recipe.fibreSmoothingUm);
}

} // namespace marion::detail
