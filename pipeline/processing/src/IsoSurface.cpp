// Iso-surface extraction by marching tetrahedra on the Kuhn (Freudenthal)
// split of every cube into six tetrahedra around its main diagonal.
//
// Why tetrahedra and not marching cubes: Lorensen's cube table decides each
// ambiguous face on its own, so two cubes can join a face differently and
// leave a hole. A tetrahedron has no ambiguous case, and the Kuhn split is
// the same in every cube (each cube face is cut along the diagonal from its
// lowest to its highest corner, which the neighbouring cube cuts alike), so
// neighbouring tetrahedra always meet in the same edges and vertices: the
// surface is a closed 2-manifold by construction, with no decider tables to
// get wrong (MC33 would give fewer triangles, at the cost of 730 cases).
//
// Every lattice point owns the seven Kuhn edges towards +x, +y, +xy, +z,
// +xz, +yz and +xyz; a vertex lives on an edge whose ends differ in
// `value >= iso`. The edge -> vertex cache holds the in-plane edges of the
// two z-slices of the current layer and the cross edges of two rows: memory
// is O(nx * ny), never O(voxels), and nothing needs clearing, because the
// vertices of a layer are created before any triangle looks them up.

#include <marion/core/Error.h>
#include <marion/processing/IsoSurface.h>
#include <marion/processing/MeshMeasures.h>

#include <glm/vec3.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace marion {
namespace {

// Cube corners and edge directions: bit 0 is +x, bit 1 is +y, bit 2 is +z.
constexpr int CORNER_Z = 4;

constexpr bool oddPermutation(std::array<int, 4> p) {
    int inversions = 0;
    for (int i = 0; i < 4; ++i) {
        for (int j = i + 1; j < 4; ++j) {
            inversions += p[static_cast<std::size_t>(i)] > p[static_cast<std::size_t>(j)] ? 1 : 0;
        }
    }
    return inversions % 2 != 0;
}

// The six Kuhn tetrahedra: for each order (a, b, c) of the axes, the corners
// 0, e_a, e_a + e_b, e_a + e_b + e_c. Their orientation is the permutation's
// sign, so odd ones swap two corners: all six are positively oriented.
constexpr std::array<std::array<int, 4>, 6> makeKuhnTets() {
    constexpr std::array<std::array<int, 3>, 6> ORDERS = {
        {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
    std::array<std::array<int, 4>, 6> tets{};
    for (std::size_t t = 0; t < 6; ++t) {
        const auto& order = ORDERS[t];
        const int first = 1 << order[0];
        const int second = first | (1 << order[1]);
        tets[t] = {0, first, second, 7};
        if (oddPermutation({order[0], order[1], order[2], 3})) {
            std::swap(tets[t][1], tets[t][2]);
        }
    }
    return tets;
}
constexpr std::array<std::array<int, 4>, 6> KUHN_TETS = makeKuhnTets();

// The surface inside one positively oriented tetrahedron for each of the 16
// inside/outside patterns, as the edges its vertices lie on, each edge
// written (inside vertex, outside vertex), in counter-clockwise order seen
// from outside. For (0, 1, 2, 3) with only 0 inside the triangle on edges
// 01, 02, 03 faces away from 0; any even permutation keeps that orientation,
// and the four (i, i^1, i^2, i^3) are even.
struct TetCase {
    int count = 0; // 0, 3 (a triangle) or 4 (a quad, cut into two)
    std::array<std::array<int, 2>, 4> edges{};
};

constexpr std::array<TetCase, 16> makeTetCases() {
    std::array<TetCase, 16> cases{};
    for (int pattern = 0; pattern < 16; ++pattern) {
        std::array<int, 4> inside{};
        std::array<int, 4> outside{};
        int in = 0;
        int out = 0;
        for (int v = 0; v < 4; ++v) {
            if ((pattern >> v) & 1) {
                inside[static_cast<std::size_t>(in++)] = v;
            } else {
                outside[static_cast<std::size_t>(out++)] = v;
            }
        }
        TetCase& c = cases[static_cast<std::size_t>(pattern)];
        if (in == 1) {
            const int i = inside[0];
            c.count = 3;
            c.edges = {{{i, i ^ 1}, {i, i ^ 2}, {i, i ^ 3}, {0, 0}}};
        } else if (in == 3) {
            const int o = outside[0];
            c.count = 3;
            c.edges = {{{o ^ 1, o}, {o ^ 3, o}, {o ^ 2, o}, {0, 0}}};
        } else if (in == 2) {
            const int i = inside[0];
            const int j = inside[1];
            int k = outside[0];
            int l = outside[1];
            if (oddPermutation({i, j, k, l})) {
                std::swap(k, l);
            }
            c.count = 4;
            c.edges = {{{i, k}, {i, l}, {j, l}, {j, k}}};
        }
    }
    return cases;
}
constexpr std::array<TetCase, 16> TET_CASES = makeTetCases();

// TET_PATTERN[t][cube] is tetrahedron t's pattern for the cube whose corner c
// is inside when bit c of `cube` is set.
constexpr std::array<std::array<std::uint8_t, 256>, 6> makeTetPatterns() {
    std::array<std::array<std::uint8_t, 256>, 6> patterns{};
    for (std::size_t t = 0; t < 6; ++t) {
        for (int cube = 0; cube < 256; ++cube) {
            int pattern = 0;
            for (int v = 0; v < 4; ++v) {
                pattern |= ((cube >> KUHN_TETS[t][static_cast<std::size_t>(v)]) & 1) << v;
            }
            patterns[t][static_cast<std::size_t>(cube)] = static_cast<std::uint8_t>(pattern);
        }
    }
    return patterns;
}
constexpr std::array<std::array<std::uint8_t, 256>, 6> TET_PATTERN = makeTetPatterns();

constexpr std::uint32_t NO_VERTEX = std::numeric_limits<std::uint32_t>::max();

std::string describe(const Volume& volume) {
    return volume.name().empty() ? std::string("volume") : "volume '" + volume.name() + "'";
}

// One z-slice of the lattice, padded by one outside point on every side.
struct Slice {
    std::vector<float> value;
    std::vector<std::uint8_t> inside;
    std::vector<std::uint8_t> rowAny; // per padded row: holds an inside point
    bool any = false;
};

template <class T> class Extractor {
public:
    Extractor(const Volume& volume, const PagedArray<T>& voxels, float iso, float outside)
        : mVolume(volume)
        , mVoxels(voxels)
        , mIso(iso)
        , mOutside(outside)
        , mDims(volume.dims())
        , mWidth(static_cast<std::size_t>(mDims.x) + 2)
        , mHeight(static_cast<std::size_t>(mDims.y) + 2)
        , mVoxelSize(volume.voxelSizeUm())
        , mOrigin(volume.originUm()) {
        const std::size_t points = mWidth * mHeight;
        for (Slice* slice : {&mLower, &mUpper}) {
            slice->value.resize(points);
            slice->inside.resize(points);
            slice->rowAny.resize(mHeight);
        }
        // Not initialised: a slot is written before it is read, and pages far
        // from the surface are never touched.
        mPlaneLower = std::make_unique_for_overwrite<std::uint32_t[]>(3 * points);
        mPlaneUpper = std::make_unique_for_overwrite<std::uint32_t[]>(3 * points);
        for (auto& row : mCross) {
            row.resize(4 * mWidth, NO_VERTEX);
        }
        mRow.resize(static_cast<std::size_t>(mDims.x));
    }

    Mesh run() {
        load(mLower, -1);
        for (int k = -1; k < mDims.z; ++k) {
            load(mUpper, k + 1);
            mUpperZ = k + 1;
            if (mLower.any || mUpper.any) {
                makePlaneVertices();
                makeCrossVertices(0);
                for (std::size_t row = 0; row + 1 < mHeight; ++row) {
                    makeCrossVertices(row + 1);
                    emitCubeRow(row);
                }
            }
            std::swap(mLower, mUpper);
            std::swap(mPlaneLower, mPlaneUpper);
        }
        return std::move(mMesh);
    }

private:
    void load(Slice& slice, int z) {
        std::fill(slice.value.begin(), slice.value.end(), mOutside);
        std::fill(slice.inside.begin(), slice.inside.end(), std::uint8_t{0});
        std::fill(slice.rowAny.begin(), slice.rowAny.end(), std::uint8_t{0});
        slice.any = false;
        if (z < 0 || z >= mDims.z) {
            return;
        }
        for (int y = 0; y < mDims.y; ++y) {
            mVoxels.copyTo(mVolume.index(0, y, z), std::span<T>(mRow));
            const std::size_t row = static_cast<std::size_t>(y) + 1;
            float* values = slice.value.data() + row * mWidth + 1;
            std::uint8_t* inside = slice.inside.data() + row * mWidth + 1;
            std::uint8_t any = 0;
            for (std::size_t x = 0; x < mRow.size(); ++x) {
                const auto v = static_cast<float>(mRow[x]);
                values[x] = v;
                inside[x] = v >= mIso ? 1 : 0;
                any |= inside[x];
            }
            slice.rowAny[row] = any;
            slice.any = slice.any || any != 0;
        }
    }

    // The vertex where the surface crosses the edge between lattice points a
    // and b (padded coordinates), interpolated from the inside end so that
    // t = (va - iso) / (va - vb) lies in [0, 1): on a at most, never on b.
    std::uint32_t makeVertex(float va, float vb, std::size_t ax, std::size_t ay, int az,
                             std::size_t bx, std::size_t by, int bz) {
        if (va < mIso) {
            std::swap(va, vb);
            std::swap(ax, bx);
            std::swap(ay, by);
            std::swap(az, bz);
        }
        if (mMesh.positions.size() >= NO_VERTEX) {
            throw DataError("extractIsoSurface(): the surface of " + describe(mVolume) +
                            " needs more than 2^32 - 1 vertices");
        }
        const double t = (static_cast<double>(va) - static_cast<double>(mIso)) /
                         (static_cast<double>(va) - static_cast<double>(vb));
        const glm::dvec3 a(static_cast<double>(ax) - 1.0, static_cast<double>(ay) - 1.0, az);
        const glm::dvec3 b(static_cast<double>(bx) - 1.0, static_cast<double>(by) - 1.0, bz);
        const glm::dvec3 lattice = a + t * (b - a);
        mMesh.positions.push_back(
            glm::vec3(glm::dvec3(mOrigin) + lattice * glm::dvec3(mVoxelSize)));
        return static_cast<std::uint32_t>(mMesh.positions.size() - 1);
    }

    // Vertices on the +x, +y and +xy edges of the upper slice.
    void makePlaneVertices() {
        const Slice& s = mUpper;
        if (!s.any) {
            return;
        }
        for (std::size_t y = 0; y < mHeight; ++y) {
            const bool nextRow = y + 1 < mHeight;
            if (s.rowAny[y] == 0 && !(nextRow && s.rowAny[y + 1] != 0)) {
                continue;
            }
            for (std::size_t x = 0; x < mWidth; ++x) {
                const std::size_t p = y * mWidth + x;
                const std::uint8_t in = s.inside[p];
                std::uint32_t* slot = &mPlaneUpper[3 * p];
                if (x + 1 < mWidth && s.inside[p + 1] != in) {
                    slot[0] =
                        makeVertex(s.value[p], s.value[p + 1], x, y, mUpperZ, x + 1, y, mUpperZ);
                }
                if (nextRow && s.inside[p + mWidth] != in) {
                    slot[1] = makeVertex(s.value[p], s.value[p + mWidth], x, y, mUpperZ, x, y + 1,
                                         mUpperZ);
                }
                if (nextRow && x + 1 < mWidth && s.inside[p + mWidth + 1] != in) {
                    slot[2] = makeVertex(s.value[p], s.value[p + mWidth + 1], x, y, mUpperZ, x + 1,
                                         y + 1, mUpperZ);
                }
            }
        }
    }

    // Vertices on the +z, +xz, +yz and +xyz edges from padded row `y` of the
    // lower slice to the upper one.
    void makeCrossVertices(std::size_t y) {
        const bool nextRow = y + 1 < mHeight;
        if (mLower.rowAny[y] == 0 && mUpper.rowAny[y] == 0 &&
            !(nextRow && mUpper.rowAny[y + 1] != 0)) {
            return;
        }
        std::uint32_t* row = mCross[y & 1].data();
        const int lowerZ = mUpperZ - 1;
        for (std::size_t x = 0; x < mWidth; ++x) {
            const std::size_t p = y * mWidth + x;
            const std::uint8_t in = mLower.inside[p];
            const float v = mLower.value[p];
            std::uint32_t* slot = row + 4 * x;
            const auto edge = [&](std::size_t dx, std::size_t dy) {
                const std::size_t q = p + dy * mWidth + dx;
                return makeVertex(v, mUpper.value[q], x, y, lowerZ, x + dx, y + dy, mUpperZ);
            };
            if (mUpper.inside[p] != in) {
                slot[0] = edge(0, 0);
            }
            if (x + 1 < mWidth && mUpper.inside[p + 1] != in) {
                slot[1] = edge(1, 0);
            }
            if (nextRow && mUpper.inside[p + mWidth] != in) {
                slot[2] = edge(0, 1);
            }
            if (nextRow && x + 1 < mWidth && mUpper.inside[p + mWidth + 1] != in) {
                slot[3] = edge(1, 1);
            }
        }
    }

    // The vertex on the edge from cube corner `origin` in direction `dir`
    // (a corner bit mask) of the cube whose lowest corner is (x, y).
    [[nodiscard]] std::uint32_t lookup(std::size_t x, std::size_t y, int origin, int dir) const {
        const std::size_t px = x + static_cast<std::size_t>(origin & 1);
        const std::size_t py = y + static_cast<std::size_t>((origin >> 1) & 1);
        if ((dir & CORNER_Z) != 0) {
            return mCross[py & 1][4 * px + static_cast<std::size_t>(dir - CORNER_Z)];
        }
        const std::uint32_t* plane =
            (origin & CORNER_Z) != 0 ? mPlaneUpper.get() : mPlaneLower.get();
        return plane[3 * (py * mWidth + px) + static_cast<std::size_t>(dir - 1)];
    }

    void emitTriangle(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
        mTriangles.insert(mTriangles.end(), {a, b, c});
    }

    [[nodiscard]] float distanceSquared(std::uint32_t a, std::uint32_t b) const {
        const glm::vec3 d = mMesh.positions[a] - mMesh.positions[b];
        return d.x * d.x + d.y * d.y + d.z * d.z;
    }

    void emitCubeRow(std::size_t y) {
        if (mLower.rowAny[y] == 0 && mLower.rowAny[y + 1] == 0 && mUpper.rowAny[y] == 0 &&
            mUpper.rowAny[y + 1] == 0) {
            return;
        }
        const std::uint8_t* lo = mLower.inside.data() + y * mWidth;
        const std::uint8_t* hi = mUpper.inside.data() + y * mWidth;
        for (std::size_t x = 0; x + 1 < mWidth; ++x) {
            const int cube = lo[x] | lo[x + 1] << 1 | lo[x + mWidth] << 2 |
                             lo[x + mWidth + 1] << 3 | hi[x] << 4 | hi[x + 1] << 5 |
                             hi[x + mWidth] << 6 | hi[x + mWidth + 1] << 7;
            if (cube == 0 || cube == 255) {
                continue;
            }
            for (std::size_t t = 0; t < 6; ++t) {
                const TetCase& c = TET_CASES[TET_PATTERN[t][static_cast<std::size_t>(cube)]];
                if (c.count == 0) {
                    continue;
                }
                std::array<std::uint32_t, 4> q{};
                for (std::size_t e = 0; e < static_cast<std::size_t>(c.count); ++e) {
                    const int a = KUHN_TETS[t][static_cast<std::size_t>(c.edges[e][0])];
                    const int b = KUHN_TETS[t][static_cast<std::size_t>(c.edges[e][1])];
                    // Kuhn corners form a chain (0 ⊂ e_a ⊂ e_a+e_b ⊂ 7): the
                    // smaller corner is the edge's origin, the xor its direction.
                    q[e] = lookup(x, y, std::min(a, b), a ^ b);
                }
                if (c.count == 3) {
                    emitTriangle(q[0], q[1], q[2]);
                } else if (distanceSquared(q[0], q[2]) <= distanceSquared(q[1], q[3])) {
                    // The cut runs through the tetrahedron's inside, never on
                    // a shared face, so either diagonal keeps the surface
                    // closed; the shorter one gives better-shaped triangles.
                    emitTriangle(q[0], q[1], q[2]);
                    emitTriangle(q[0], q[2], q[3]);
                } else {
                    emitTriangle(q[0], q[1], q[3]);
                    emitTriangle(q[1], q[2], q[3]);
                }
            }
        }
        mMesh.indices.append(mTriangles);
        mTriangles.clear();
    }

    const Volume& mVolume;
    const PagedArray<T>& mVoxels;
    float mIso;
    float mOutside;
    glm::ivec3 mDims;
    std::size_t mWidth;  // padded points per row: nx + 2
    std::size_t mHeight; // padded rows: ny + 2
    glm::vec3 mVoxelSize;
    glm::vec3 mOrigin;
    int mUpperZ = 0; // lattice z of mUpper
    Slice mLower;
    Slice mUpper;
    std::unique_ptr<std::uint32_t[]> mPlaneLower; // 3 per point: +x, +y, +xy
    std::unique_ptr<std::uint32_t[]> mPlaneUpper;
    std::vector<std::uint32_t> mTriangles; // a cube row's, appended to the mesh in one go
    std::array<std::vector<std::uint32_t>, 2> mCross; // 4 per point of two rows
    std::vector<T> mRow;
    Mesh mMesh;
};

struct Scan {
    double min = std::numeric_limits<double>::infinity();
    double max = -std::numeric_limits<double>::infinity();
};

Scan scanValues(const Volume& volume) {
    return volume.visit([&volume](const auto& voxels) {
        using T = typename std::decay_t<decltype(voxels)>::value_type;
        Scan scan;
        voxels.forEachBlock([&](std::span<const T> block, std::size_t first) {
            for (std::size_t i = 0; i < block.size(); ++i) {
                const auto v = static_cast<double>(block[i]);
                if constexpr (std::is_floating_point_v<T>) {
                    if (!std::isfinite(v)) {
                        const std::size_t at = first + i;
                        const auto nx = static_cast<std::size_t>(volume.dims().x);
                        const auto ny = static_cast<std::size_t>(volume.dims().y);
                        throw DataError("extractIsoSurface(): " + describe(volume) +
                                        " has a non-finite value at voxel (" +
                                        std::to_string(at % nx) + ", " +
                                        std::to_string(at / nx % ny) + ", " +
                                        std::to_string(at / (nx * ny)) + ")");
                    }
                }
                scan.min = std::min(scan.min, v);
                scan.max = std::max(scan.max, v);
            }
        });
        return scan;
    });
}

} // namespace

Mesh extractIsoSurface(const Volume& volume, float isoValue) {
    if (!std::isfinite(isoValue)) {
        throw ConfigError("extractIsoSurface(): the iso-value for " + describe(volume) +
                          " is not finite");
    }
    const glm::vec3 origin = volume.originUm();
    if (!std::isfinite(origin.x) || !std::isfinite(origin.y) || !std::isfinite(origin.z)) {
        throw DataError("extractIsoSurface(): " + describe(volume) + " has a non-finite origin");
    }
    const Scan scan = scanValues(volume);
    const auto iso = static_cast<double>(isoValue);
    if (scan.min == scan.max || scan.max < iso) {
        return {};
    }
    // The outside mirrors the largest value about the iso-value. When the
    // maximum is the iso-value itself, the smallest value is below it (the
    // volume is not constant) and sets the distance instead.
    const double spread = scan.max > iso ? scan.max - iso : iso - scan.min;
    float outside = static_cast<float>(
        std::max(iso - spread, static_cast<double>(std::numeric_limits<float>::lowest())));
    if (!(outside < isoValue)) {
        outside = std::nextafter(isoValue, -std::numeric_limits<float>::infinity());
    }
    Mesh mesh = volume.visit([&](const auto& voxels) {
        using T = typename std::decay_t<decltype(voxels)>::value_type;
        return Extractor<T>(volume, voxels, isoValue, outside).run();
    });
    computeVertexNormals(mesh);
    return mesh;
}

} // namespace marion
