#include <marion/core/Error.h>
#include <marion/processing/CellBound.h>
#include <marion/processing/DistanceTransform.h>
#include <marion/processing/MeshMeasures.h>

#include <glm/geometric.hpp>
#include <glm/vec2.hpp>
#include <glm/vector_relational.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <optional>
#include <vector>

namespace marion {
namespace {

struct Crossing {
    std::size_t column;
    float z;
    int sign; // +1 entering (the face looks against the column), -1 leaving
    bool operator<(const Crossing& other) const noexcept {
        return column != other.column ? column < other.column : z < other.z;
    }
};

// Adds `add` to every voxel of `solid` that columns along `axis` find inside
// `surface`: the signed crossings of each column (non-zero winding). An open
// surface can leave a column's winding unbalanced at the top; nothing above
// its last crossing is filled.
void fillAlong(const Mesh& surface, const Volume& solid, int axis, PagedArray<std::uint8_t>& fill,
               std::uint8_t add) {
    // (u, v, w): a cyclic permutation of (x, y, z) with w along the columns,
    // so a triangle counter-clockwise in (u, v) faces +w.
    const int u = (axis + 1) % 3;
    const int v = (axis + 2) % 3;
    const int w = axis;
    const glm::ivec3 dims = solid.dims();
    const glm::dvec3 o(solid.originUm());
    const double h = double(solid.voxelSizeUm().x);
    // A tiny offset, so that a column through a shared edge or vertex is not
    // counted twice.
    const double jitterU = 1.0e-4 * std::numbers::sqrt2;
    const double jitterV = 1.0e-4 * std::numbers::pi / 3.0;
    const auto columns = std::size_t(dims[u]);
    std::vector<Crossing> crossings;
    for (std::size_t t = 0; t + 2 < surface.indices.size(); t += 3) {
        glm::dvec3 p[3];
        glm::dvec2 q[3];
        for (int k = 0; k < 3; ++k) {
            p[k] = (glm::dvec3(surface.positions[surface.indices[t + std::size_t(k)]]) - o) / h;
            q[k] = glm::dvec2(p[k][u], p[k][v]);
        }
        const double area =
            (q[1].x - q[0].x) * (q[2].y - q[0].y) - (q[2].x - q[0].x) * (q[1].y - q[0].y);
        if (area == 0.0) {
            continue; // seen edge-on from the columns
        }
        const int i0 = std::max(0, int(std::floor(std::min({q[0].x, q[1].x, q[2].x}))));
        const int i1 = std::min(dims[u] - 1, int(std::ceil(std::max({q[0].x, q[1].x, q[2].x}))));
        const int j0 = std::max(0, int(std::floor(std::min({q[0].y, q[1].y, q[2].y}))));
        const int j1 = std::min(dims[v] - 1, int(std::ceil(std::max({q[0].y, q[1].y, q[2].y}))));
        for (int j = j0; j <= j1; ++j) {
            for (int i = i0; i <= i1; ++i) {
                const glm::dvec2 c(double(i) + jitterU, double(j) + jitterV);
                const double w0 =
                    ((q[1].x - c.x) * (q[2].y - c.y) - (q[2].x - c.x) * (q[1].y - c.y)) / area;
                const double w1 =
                    ((q[2].x - c.x) * (q[0].y - c.y) - (q[0].x - c.x) * (q[2].y - c.y)) / area;
                const double w2 = 1.0 - w0 - w1;
                if (w0 < 0.0 || w1 < 0.0 || w2 < 0.0) {
                    continue;
                }
                const double depth = w0 * p[0][w] + w1 * p[1][w] + w2 * p[2][w];
                crossings.push_back(
                    {std::size_t(i) + std::size_t(j) * columns, float(depth), area > 0.0 ? -1 : 1});
            }
        }
    }
    std::sort(crossings.begin(), crossings.end());
    for (std::size_t k = 0; k < crossings.size();) {
        std::size_t end = k;
        while (end < crossings.size() && crossings[end].column == crossings[k].column) {
            ++end;
        }
        glm::ivec3 voxel(0);
        voxel[u] = int(crossings[k].column % columns);
        voxel[v] = int(crossings[k].column / columns);
        int winding = 0;
        for (std::size_t c = k; c + 1 < end; ++c) {
            winding += crossings[c].sign;
            if (winding == 0) {
                continue;
            }
            const int from = std::max(0, int(std::ceil(crossings[c].z)));
            const int to = std::min(dims[w] - 1, int(std::floor(crossings[c + 1].z)));
            for (int d = from; d <= to; ++d) {
                voxel[w] = d;
                fill[solid.index(voxel.x, voxel.y, voxel.z)] += add;
            }
        }
        k = end;
    }
}

// Pieces of a mesh joined through shared vertices: a label per vertex.
std::vector<std::uint32_t> vertexPieces(const Mesh& mesh, std::uint32_t& count) {
    std::vector<std::uint32_t> parent(mesh.vertexCount());
    std::iota(parent.begin(), parent.end(), 0u);
    const auto find = [&](std::uint32_t x) {
        while (parent[x] != x) {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        return x;
    };
    for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
        const std::uint32_t a = find(mesh.indices[t]);
        for (int k = 1; k < 3; ++k) {
            const std::uint32_t b = find(mesh.indices[t + std::size_t(k)]);
            if (a != b) {
                parent[std::max(a, b)] = std::min(a, b);
            }
        }
    }
    std::vector<std::uint32_t> label(parent.size());
    std::vector<std::uint32_t> rootLabel(parent.size(), UINT32_MAX);
    count = 0;
    for (std::uint32_t v = 0; v < parent.size(); ++v) {
        const std::uint32_t r = find(v);
        if (rootLabel[r] == UINT32_MAX) {
            rootLabel[r] = count++;
        }
        label[v] = rootLabel[r];
    }
    return label;
}

} // namespace

CellBound::CellBound(const Mesh& surface, float marginUm, std::optional<float> maxExcursionUm,
                     std::size_t maxVoxels)
    : mMaxExcursionUm(maxExcursionUm.value_or(2.0f * marginUm)) {
    if (surface.triangleCount() == 0) {
        throw DataError("the bound has no surface to be inside of");
    }
    if (!std::isfinite(marginUm) || marginUm < 0.0f) {
        throw DataError("the bound's margin must be finite and at least 0, not " +
                        std::to_string(marginUm));
    }
    if (!(mMaxExcursionUm >= 0.0f)) {
        throw DataError("the bound's excursion limit must be at least 0, not " +
                        std::to_string(mMaxExcursionUm));
    }
    mBoundaryEdges = measureMesh(surface).boundaryEdges;
    const Bounds b = surface.bounds();
    const glm::vec3 extent = b.max - b.min + 2.0f * marginUm;
    // A third of the margin resolves it; 0.05 µm is finer than any stack.
    float h = std::max(0.05f, marginUm / 3.0f);
    const auto voxels = [&](float s) {
        const glm::dvec3 n = glm::ceil(glm::dvec3(extent) / double(s)) + 3.0;
        return n.x * n.y * n.z;
    };
    while (voxels(h) > double(maxVoxels)) {
        h *= 1.25f;
    }
    mSpacing = h;
    const glm::vec3 origin = b.min - marginUm - h;
    const glm::ivec3 dims = glm::ivec3(glm::ceil(extent / h)) + 3;
    Volume solid(dims, VoxelType::UInt8, glm::vec3(h), origin);

    PagedArray<std::uint8_t>& fill = solid.voxels<std::uint8_t>();
    if (mBoundaryEdges == 0) {
        fillAlong(surface, solid, 2, fill, 1);
    } else {
        // An open surface: columns along each axis vote, and a voxel that
        // two of the three find inside is inside, so a hole on one side
        // spoils only the columns that pass through it.
        for (int axis = 0; axis < 3; ++axis) {
            fillAlong(surface, solid, axis, fill, 1);
        }
        fill.forEachBlock([](std::span<std::uint8_t> block, std::size_t) {
            for (std::uint8_t& v : block) {
                v = v >= 2 ? 1 : 0;
            }
        });
    }
    // 2 in the solid, 1 in the margin around it, 0 outside.
    const Volume distance = distanceToMask(solid);
    const PagedArray<float>& d = distance.voxels<float>();
    for (std::size_t i = 0; i < fill.size(); ++i) {
        fill[i] = d[i] == 0.0f ? 2 : (d[i] <= marginUm ? 1 : 0);
    }
    mInside = std::make_shared<const Volume>(std::move(solid));
}

int CellBound::depth(glm::vec3 p) const noexcept {
    const std::optional<glm::ivec3> v = mInside->voxelAt(p);
    return v ? int(mInside->voxels<std::uint8_t>()[mInside->index(v->x, v->y, v->z)]) : 0;
}

bool CellBound::contains(glm::vec3 p) const noexcept {
    return depth(p) != 0;
}

FibreSet CellBound::clip(const FibreSet& fibres, ClipReport* report) const {
    FibreSet out;
    ClipReport local;
    double before = 0.0;
    std::vector<int> depths;
    std::vector<bool> kept;
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        const std::vector<glm::vec3> points = fibres.fibrePoints(f);
        const std::vector<float> radii = fibres.fibreRadii(f);
        const std::uint32_t id = fibres.fibres()[f].id;
        before += fibres.length(f);
        const std::size_t n = points.size();
        depths.resize(n);
        kept.assign(n, false);
        for (std::size_t k = 0; k < n; ++k) {
            depths[k] = depth(points[k]);
            kept[k] = depths[k] == 2;
        }
        // A run of points in the margin is an excursion out of the solid:
        // kept when its arc (half of each segment at its ends included) is
        // short, cut at the solid's surface when the fibre runs along the
        // outside for longer.
        const auto segment = [&](std::size_t a) {
            return glm::distance(points[a], points[a + 1]);
        };
        for (std::size_t a = 0; a < n;) {
            if (depths[a] != 1) {
                ++a;
                continue;
            }
            std::size_t b = a;
            float arc = 0.0f;
            while (b + 1 < n && depths[b + 1] == 1) {
                arc += segment(b);
                ++b;
            }
            arc += (a > 0 ? 0.5f * segment(a - 1) : 0.0f) + (b + 1 < n ? 0.5f * segment(b) : 0.0f);
            if (arc <= mMaxExcursionUm) {
                std::fill(kept.begin() + std::ptrdiff_t(a), kept.begin() + std::ptrdiff_t(b + 1),
                          true);
            } else {
                ++local.piecesDropped;
            }
            a = b + 1;
        }
        std::vector<glm::vec3> piece;
        std::vector<float> pieceRadii;
        bool entersSolid = false;
        const auto flush = [&] {
            if (piece.size() >= 2 && entersSolid) {
                out.addFibre(id, piece, pieceRadii);
                ++local.piecesKept;
            } else if (!piece.empty()) {
                ++local.piecesDropped;
            }
            piece.clear();
            pieceRadii.clear();
            entersSolid = false;
        };
        // Where the segment from a kept point to one that is not leaves what
        // is kept, by bisection: the solid when the other point lies in a
        // long excursion, the margin's outer edge when it lies outside.
        const auto crossing = [&](std::size_t in, std::size_t outIndex) {
            const int level = depths[outIndex] == 1 ? 2 : 1;
            float lo = 0.0f, hi = 1.0f;
            const float steps = glm::length(points[outIndex] - points[in]) / (0.01f * mSpacing);
            for (int k = 0; k < 24 && (hi - lo) * steps > 1.0f; ++k) {
                const float mid = 0.5f * (lo + hi);
                (depth(glm::mix(points[in], points[outIndex], mid)) >= level ? lo : hi) = mid;
            }
            return lo;
        };
        const auto push = [&](std::size_t a, std::size_t b, float t) {
            piece.push_back(glm::mix(points[a], points[b], t));
            if (!radii.empty()) {
                pieceRadii.push_back(glm::mix(radii[a], radii[b], t));
            }
        };
        for (std::size_t k = 0; k < n; ++k) {
            entersSolid = entersSolid || depths[k] == 2;
            if (kept[k] && k > 0 && !kept[k - 1]) {
                push(k, k - 1, crossing(k, k - 1));
            }
            if (kept[k]) {
                push(k, k, 0.0f);
            } else if (k > 0 && kept[k - 1]) {
                push(k - 1, k, crossing(k - 1, k));
                flush();
            }
        }
        flush();
    }
    local.keptFraction = before > 0.0 ? out.totalLength() / before : 1.0;
    if (report != nullptr) {
        *report = local;
    }
    return out;
}

Volume CellBound::clip(const Volume& volume, ClipReport* report) const {
    const glm::ivec3 d = volume.dims();
    const glm::vec3 size = volume.voxelSizeUm();
    const glm::vec3 origin = volume.originUm();
    // The volume's voxels that the bound's grid covers.
    const glm::vec3 lo = (mInside->originUm() - origin) / size;
    const glm::vec3 hi =
        (mInside->originUm() + glm::vec3(mInside->dims()) * mSpacing - origin) / size;
    // Clamped as floats first: a bound far from the volume must not overflow int.
    const glm::vec3 top(d - 1);
    const glm::ivec3 first(glm::clamp(glm::floor(lo), glm::vec3(0.0f), top));
    const glm::ivec3 last(glm::clamp(glm::ceil(hi), glm::vec3(0.0f), top));
    if (!glm::all(glm::lessThan(lo, glm::vec3(d))) ||
        !glm::all(glm::greaterThan(hi, glm::vec3(-1.0f)))) {
        if (report != nullptr) {
            *report = {.keptFraction = 0.0, .piecesKept = 0, .piecesDropped = 1};
        }
        Volume empty(glm::ivec3(1), volume.type(), size, origin);
        empty.setName(volume.name());
        return empty;
    }
    glm::ivec3 keptMin(INT32_MAX), keptMax(INT32_MIN);
    std::vector<std::uint8_t> inside(volume.voxelCount(), 0);
    std::size_t kept = 0;
    for (int z = first.z; z <= last.z; ++z) {
        for (int y = first.y; y <= last.y; ++y) {
            for (int x = first.x; x <= last.x; ++x) {
                if (contains(origin + glm::vec3(x, y, z) * size)) {
                    inside[volume.index(x, y, z)] = 1;
                    keptMin = glm::min(keptMin, glm::ivec3(x, y, z));
                    keptMax = glm::max(keptMax, glm::ivec3(x, y, z));
                    ++kept;
                }
            }
        }
    }
    if (report != nullptr) {
        report->keptFraction = double(kept) / double(volume.voxelCount());
        report->piecesKept = kept > 0 ? 1 : 0;
        report->piecesDropped = kept > 0 ? 0 : 1;
    }
    if (kept == 0) {
        Volume empty(glm::ivec3(1), volume.type(), size, origin);
        empty.setName(volume.name());
        return empty;
    }
    const glm::ivec3 dims = keptMax - keptMin + 1;
    Volume out(dims, volume.type(), size, origin + glm::vec3(keptMin) * size);
    out.setName(volume.name());
    volume.visit([&](const auto& src) {
        using T = typename std::decay_t<decltype(src)>::value_type;
        PagedArray<T>& dst = out.template voxels<T>();
        for (int z = 0; z < dims.z; ++z) {
            for (int y = 0; y < dims.y; ++y) {
                for (int x = 0; x < dims.x; ++x) {
                    const std::size_t i = volume.index(x + keptMin.x, y + keptMin.y, z + keptMin.z);
                    dst[out.index(x, y, z)] = inside[i] != 0 ? src[i] : T{};
                }
            }
        }
    });
    return out;
}

Mesh CellBound::clip(const Mesh& mesh, ClipReport* report) const {
    std::uint32_t pieces = 0;
    const std::vector<std::uint32_t> piece = vertexPieces(mesh, pieces);
    std::vector<std::size_t> inside(pieces, 0), total(pieces, 0);
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        ++total[piece[v]];
        inside[piece[v]] += contains(mesh.positions[v]) ? 1u : 0u;
    }
    std::vector<bool> keep(pieces);
    ClipReport local;
    std::size_t keptVertices = 0;
    for (std::uint32_t p = 0; p < pieces; ++p) {
        keep[p] = 2 * inside[p] >= total[p];
        (keep[p] ? local.piecesKept : local.piecesDropped) += 1;
        local.piecesStraddling += inside[p] > 0 && inside[p] < total[p] ? 1u : 0u;
        keptVertices += keep[p] ? total[p] : 0;
    }
    local.keptFraction =
        mesh.vertexCount() > 0 ? double(keptVertices) / double(mesh.vertexCount()) : 1.0;
    if (report != nullptr) {
        *report = local;
    }
    if (local.piecesDropped == 0) {
        return mesh;
    }
    Mesh out;
    std::vector<std::uint32_t> remap(mesh.vertexCount(), UINT32_MAX);
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        if (keep[piece[v]]) {
            remap[v] = static_cast<std::uint32_t>(out.positions.size());
            out.positions.push_back(mesh.positions[v]);
            if (!mesh.normals.empty()) {
                out.normals.push_back(mesh.normals[v]);
            }
        }
    }
    for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
        if (remap[mesh.indices[t]] != UINT32_MAX) {
            for (int k = 0; k < 3; ++k) {
                out.indices.push_back(remap[mesh.indices[t + std::size_t(k)]]);
            }
        }
    }
    return out;
}

} // namespace marion
