#include <marion/core/Assert.h>
#include <marion/core/Error.h>
#include <marion/processing/DistanceTransform.h>
#include <marion/processing/Segmentation.h>

#include <glm/common.hpp>

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <sstream>
#include <vector>

namespace marion {
namespace {

// Priority levels of the flood: a bucket queue over quantised priorities is
// O(n), against O(n log n) for a heap of tens of millions of voxels.
constexpr int LEVELS = 4096;

glm::vec3 voxelCentre(const Volume& geometry, std::size_t index) {
    const glm::ivec3 d = geometry.dims();
    const std::size_t x = index % std::size_t(d.x);
    const std::size_t y = (index / std::size_t(d.x)) % std::size_t(d.y);
    const std::size_t z = index / (std::size_t(d.x) * std::size_t(d.y));
    return geometry.originUm() + glm::vec3(float(x), float(y), float(z)) * geometry.voxelSizeUm();
}

} // namespace

ComponentLabels seededWatershed(const Volume& mask, const Volume& seeds, WatershedField field,
                                const Volume* intensity) {
    if (seeds.dims() != mask.dims()) {
        throw DataError("watershed: the seeds have other dimensions than the mask");
    }
    return seededWatershed(mask, labelComponents(seeds, Connectivity::Full26), field, intensity);
}

ComponentLabels instanceLabels(const Volume& labels, const Volume& like) {
    const bool sameGrid = labels.dims() == like.dims() &&
                          labels.voxelSizeUm() == like.voxelSizeUm() &&
                          labels.originUm() == like.originUm();
    const glm::ivec3 d = like.dims();
    ComponentLabels out;
    out.dims = d;
    out.labels.resize(like.voxelCount(), 0);
    labels.visit([&](const auto& v) {
        // The label under each voxel of `like`, 0 off the label volume.
        const auto sample = [&](std::size_t i) -> double {
            if (sameGrid) {
                return static_cast<double>(v[i]);
            }
            const glm::vec3 p = voxelCentre(like, i);
            const std::optional<glm::ivec3> at = labels.voxelAt(p);
            return at ? static_cast<double>(v[labels.index(at->x, at->y, at->z)]) : 0.0;
        };
        const auto isObject = [](double x) {
            return x != 0.0 && std::isfinite(x);
        };
        std::vector<double> distinct;
        for (std::size_t i = 0; i < like.voxelCount(); ++i) {
            const double x = sample(i);
            // Runs of one object are long: skip repeats before sorting.
            if (isObject(x) && (distinct.empty() || distinct.back() != x)) {
                distinct.push_back(x);
            }
        }
        std::sort(distinct.begin(), distinct.end());
        distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
        if (distinct.size() >= std::numeric_limits<std::uint32_t>::max()) {
            throw DataError("instance labels: more objects than a region label can index");
        }
        out.sizes.assign(distinct.size() + 1, 0);
        for (std::size_t i = 0; i < like.voxelCount(); ++i) {
            const double x = sample(i);
            if (!isObject(x)) {
                ++out.sizes[0];
                continue;
            }
            const auto l = static_cast<std::uint32_t>(
                std::lower_bound(distinct.begin(), distinct.end(), x) - distinct.begin() + 1);
            out.labels[i] = l;
            ++out.sizes[l];
        }
    });
    return out;
}

ComponentLabels seededWatershed(const Volume& mask, const ComponentLabels& markers,
                                WatershedField field, const Volume* intensity) {
    if (markers.dims != mask.dims()) {
        throw DataError("watershed: the seeds have other dimensions than the mask");
    }
    if (field == WatershedField::Intensity &&
        (intensity == nullptr || intensity->dims() != mask.dims())) {
        throw DataError("watershed: flooding by intensity needs an intensity volume of the "
                        "mask's dimensions");
    }
    const glm::ivec3 d = mask.dims();
    const std::size_t count = mask.voxelCount();
    if (count > std::numeric_limits<std::uint32_t>::max()) {
        throw DataError("watershed: the mask has more voxels than a region label can index");
    }
    // Priorities 0 (first) .. LEVELS - 1.
    std::vector<std::uint16_t> level(count, 0);
    if (field == WatershedField::Distance) {
        const Volume distance = distanceToBackground(mask);
        const PagedArray<float>& dist = distance.voxels<float>();
        float top = 0.0f;
        for (std::size_t i = 0; i < count; ++i) {
            if (std::isfinite(dist[i])) {
                top = std::max(top, dist[i]);
            }
        }
        for (std::size_t i = 0; i < count; ++i) {
            const float t = top > 0.0f && std::isfinite(dist[i]) ? dist[i] / top : 1.0f;
            level[i] = static_cast<std::uint16_t>(std::lround((1.0f - t) * float(LEVELS - 1)));
        }
    } else {
        const ValueRange range = intensity->valueRange();
        const double span = range.max - range.min;
        for (std::size_t i = 0; i < count; ++i) {
            const int x = int(i % std::size_t(d.x));
            const int y = int((i / std::size_t(d.x)) % std::size_t(d.y));
            const int z = int(i / (std::size_t(d.x) * std::size_t(d.y)));
            const double t =
                span > 0.0 ? (double(intensity->valueAt(x, y, z)) - range.min) / span : 0.0;
            level[i] = static_cast<std::uint16_t>(std::lround(t * double(LEVELS - 1)));
        }
    }

    ComponentLabels regions;
    regions.dims = d;
    regions.labels.resize(count, 0);
    regions.sizes.assign(1, 0);
    std::vector<std::vector<std::uint32_t>> buckets(LEVELS);
    std::vector<std::uint8_t> on(count);
    mask.visit([&](const auto& voxels) {
        for (std::size_t i = 0; i < count; ++i) {
            on[i] = voxels[i] != 0 ? 1 : 0;
        }
    });
    const auto onMask = [&](std::size_t i) {
        return on[i] != 0;
    };
    // Seed regions: label l + 1 for marker l + 1 (only its voxels on the mask).
    std::vector<std::size_t> seedVoxels(markers.count() + 1, 0);
    for (std::size_t i = 0; i < count; ++i) {
        const std::uint32_t m = markers.labels[i];
        if (m != 0 && onMask(i)) {
            regions.labels[i] = m;
            ++seedVoxels[m];
            buckets[level[i]].push_back(static_cast<std::uint32_t>(i));
        }
    }
    for (std::uint32_t m = 1; m <= markers.count(); ++m) {
        if (seedVoxels[m] == 0) {
            // Where the seed lies, for the message: its first voxel.
            std::size_t first = 0;
            while (markers.labels[first] != m) {
                ++first;
            }
            const glm::vec3 p = voxelCentre(mask, first);
            std::ostringstream where;
            where << "seed " << m << " (" << markers.sizes[m] << " voxels, first at " << p.x << ", "
                  << p.y << ", " << p.z << " µm) lies wholly outside the mask it splits";
            throw DataError(where.str());
        }
    }
    regions.sizes.resize(markers.count() + 1, 0);
    const std::ptrdiff_t sx = 1, sy = d.x, sz = std::ptrdiff_t(d.x) * d.y;
    for (int lvl = 0; lvl < LEVELS; ++lvl) {
        std::vector<std::uint32_t>& bucket = buckets[std::size_t(lvl)];
        // The bucket grows while it is drained: voxels reached at a lower
        // level than the current join it (the flood never goes back).
        for (std::size_t k = 0; k < bucket.size(); ++k) {
            const std::size_t i = bucket[k];
            const std::uint32_t label = regions.labels[i];
            ++regions.sizes[label];
            const int x = int(i % std::size_t(d.x));
            const int y = int((i / std::size_t(d.x)) % std::size_t(d.y));
            const int z = int(i / (std::size_t(d.x) * std::size_t(d.y)));
            const std::pair<bool, std::ptrdiff_t> steps[6] = {{x > 0, -sx}, {x + 1 < d.x, sx},
                                                              {y > 0, -sy}, {y + 1 < d.y, sy},
                                                              {z > 0, -sz}, {z + 1 < d.z, sz}};
            for (const auto& [inside, step] : steps) {
                if (!inside) {
                    continue;
                }
                const std::size_t j = std::size_t(std::ptrdiff_t(i) + step);
                if (regions.labels[j] != 0 || !onMask(j)) {
                    continue;
                }
                regions.labels[j] = label;
                const int to = std::max(lvl, int(level[j]));
                buckets[std::size_t(to)].push_back(static_cast<std::uint32_t>(j));
            }
        }
        std::vector<std::uint32_t>().swap(bucket);
    }
    // Mask voxels no seed reached: their own components, labelled after.
    Volume rest(d, VoxelType::UInt8, mask.voxelSizeUm(), mask.originUm());
    bool anyRest = false;
    {
        PagedArray<std::uint8_t>& r = rest.voxels<std::uint8_t>();
        for (std::size_t i = 0; i < count; ++i) {
            if (regions.labels[i] == 0 && onMask(i)) {
                r[i] = 1;
                anyRest = true;
            }
        }
    }
    if (anyRest) {
        const ComponentLabels others = labelComponents(rest, Connectivity::Face6);
        const auto base = static_cast<std::uint32_t>(regions.sizes.size() - 1);
        for (std::size_t i = 0; i < count; ++i) {
            if (others.labels[i] != 0) {
                regions.labels[i] = base + others.labels[i];
            }
        }
        for (std::size_t l = 1; l < others.sizes.size(); ++l) {
            regions.sizes.push_back(others.sizes[l]);
        }
    }
    regions.sizes[0] = count;
    for (std::size_t l = 1; l < regions.sizes.size(); ++l) {
        regions.sizes[0] -= regions.sizes[l];
    }
    return regions;
}

std::optional<std::uint32_t> pickRegion(const ComponentLabels& regions, const Volume& geometry,
                                        SelectMode mode, glm::vec3 pointUm) {
    if (regions.count() == 0) {
        return std::nullopt;
    }
    if (mode == SelectMode::Largest) {
        std::uint32_t best = 1;
        for (std::uint32_t l = 2; l < regions.sizes.size(); ++l) {
            if (regions.sizes[l] > regions.sizes[best]) {
                best = l;
            }
        }
        return best;
    }
    MARION_ASSERT(mode == SelectMode::Centre || mode == SelectMode::Containing,
                  "pickRegion: the mode picks no single region");
    const glm::ivec3 d = geometry.dims();
    const glm::vec3 size = geometry.voxelSizeUm();
    glm::vec3 target = pointUm;
    if (mode == SelectMode::Centre) {
        target = geometry.originUm() + (glm::vec3(d) - 1.0f) * 0.5f * size;
    } else {
        if (const std::optional<glm::ivec3> v = geometry.voxelAt(pointUm)) {
            if (const std::uint32_t l = regions.labels[geometry.index(v->x, v->y, v->z)]; l != 0) {
                return l;
            }
        }
    }
    std::vector<double> nearest(regions.sizes.size(), std::numeric_limits<double>::infinity());
    const std::size_t count = regions.labels.size();
    for (std::size_t i = 0; i < count; ++i) {
        const std::uint32_t l = regions.labels[i];
        if (l == 0) {
            continue;
        }
        const glm::dvec3 delta = glm::dvec3(voxelCentre(geometry, i)) - glm::dvec3(target);
        nearest[l] =
            std::min(nearest[l], delta.x * delta.x + delta.y * delta.y + delta.z * delta.z);
    }
    std::uint32_t best = 1;
    for (std::uint32_t l = 2; l < nearest.size(); ++l) {
        if (nearest[l] < nearest[best] ||
            (nearest[l] == nearest[best] && regions.sizes[l] > regions.sizes[best])) {
            best = l;
        }
    }
    return best;
}

Volume regionMask(const ComponentLabels& regions, const Volume& geometry, std::uint32_t label) {
    Volume out(geometry.dims(), VoxelType::UInt8, geometry.voxelSizeUm(), geometry.originUm());
    PagedArray<std::uint8_t>& m = out.voxels<std::uint8_t>();
    for (std::size_t i = 0; i < regions.labels.size(); ++i) {
        m[i] = regions.labels[i] == label ? 1 : 0;
    }
    return out;
}

Volume allRegionsMask(const ComponentLabels& regions, const Volume& geometry) {
    Volume out(geometry.dims(), VoxelType::UInt8, geometry.voxelSizeUm(), geometry.originUm());
    PagedArray<std::uint8_t>& m = out.voxels<std::uint8_t>();
    const glm::ivec3 d = geometry.dims();
    for (int z = 0; z < d.z; ++z) {
        for (int y = 0; y < d.y; ++y) {
            for (int x = 0; x < d.x; ++x) {
                const std::size_t i = geometry.index(x, y, z);
                const std::uint32_t l = regions.labels[i];
                if (l == 0) {
                    continue;
                }
                // A voxel beside a higher label is the gap between them.
                bool border = false;
                const glm::ivec3 steps[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
                for (const glm::ivec3& s : steps) {
                    const glm::ivec3 n(x + s.x, y + s.y, z + s.z);
                    if (geometry.contains(n.x, n.y, n.z)) {
                        const std::uint32_t other = regions.labels[geometry.index(n.x, n.y, n.z)];
                        border = border || (other != 0 && other != l);
                    }
                }
                m[i] = border ? 0 : 1;
            }
        }
    }
    return out;
}

Volume labelMask(const Volume& labels, std::uint32_t label, std::size_t* count) {
    Volume out(labels.dims(), VoxelType::UInt8, labels.voxelSizeUm(), labels.originUm());
    out.setName(labels.name());
    PagedArray<std::uint8_t>& m = out.voxels<std::uint8_t>();
    std::size_t n = 0;
    labels.visit([&](const auto& v) {
        for (std::size_t i = 0; i < v.size(); ++i) {
            const bool on = static_cast<double>(v[i]) == static_cast<double>(label);
            m[i] = on ? 1 : 0;
            n += on ? 1 : 0;
        }
    });
    if (count != nullptr) {
        *count = n;
    }
    return out;
}

} // namespace marion
