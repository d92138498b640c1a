#include "MeshAdjacency.h"

#include <marion/processing/MeshMeasures.h>
#include <marion/processing/MeshSimplification.h>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

namespace marion {
namespace {

// The symmetric 4x4 matrix [A b; b^T c] of a sum of squared plane distances
// (n . p + d)^2, each weighted by its triangle's area (Garland & Heckbert §5).
struct Quadric {
    double a00 = 0, a01 = 0, a02 = 0, a11 = 0, a12 = 0, a22 = 0;
    double b0 = 0, b1 = 0, b2 = 0;
    double c = 0;

    static Quadric plane(const glm::dvec3& n, double d, double weight) {
        Quadric q;
        q.a00 = weight * n.x * n.x;
        q.a01 = weight * n.x * n.y;
        q.a02 = weight * n.x * n.z;
        q.a11 = weight * n.y * n.y;
        q.a12 = weight * n.y * n.z;
        q.a22 = weight * n.z * n.z;
        q.b0 = weight * n.x * d;
        q.b1 = weight * n.y * d;
        q.b2 = weight * n.z * d;
        q.c = weight * d * d;
        return q;
    }
    Quadric& operator+=(const Quadric& o) {
        a00 += o.a00;
        a01 += o.a01;
        a02 += o.a02;
        a11 += o.a11;
        a12 += o.a12;
        a22 += o.a22;
        b0 += o.b0;
        b1 += o.b1;
        b2 += o.b2;
        c += o.c;
        return *this;
    }
    [[nodiscard]] double error(const glm::dvec3& p) const {
        const double ax = a00 * p.x + a01 * p.y + a02 * p.z;
        const double ay = a01 * p.x + a11 * p.y + a12 * p.z;
        const double az = a02 * p.x + a12 * p.y + a22 * p.z;
        return p.x * ax + p.y * ay + p.z * az + 2.0 * (b0 * p.x + b1 * p.y + b2 * p.z) + c;
    }
};

Quadric operator+(Quadric a, const Quadric& b) {
    a += b;
    return a;
}

struct Candidate {
    float cost;
    std::uint32_t u;
    std::uint32_t v;
    std::uint32_t stamp; // version[u] + version[v] when made: both only grow
};

// A 4-ary min-heap of candidates: four 16-byte children share a cache line,
// so a sift-down over millions of candidates misses half as often as with
// std::push_heap / pop_heap, which dominated the simplification's profile.
class CandidateHeap {
public:
    [[nodiscard]] bool empty() const noexcept { return mItems.empty(); }
    void clear() noexcept { mItems.clear(); }
    void reserve(std::size_t n) { mItems.reserve(n); }
    // Adds without ordering; call heapify() before the next top() or pop().
    void add(const Candidate& c) { mItems.push_back(c); }
    void heapify() {
        for (std::size_t i = mItems.size() / 4 + 1; i-- > 0;) {
            siftDown(i);
        }
    }
    void push(const Candidate& c) {
        std::size_t i = mItems.size();
        mItems.push_back(c);
        while (i > 0) {
            const std::size_t parent = (i - 1) / 4;
            if (!(c.cost < mItems[parent].cost)) {
                break;
            }
            mItems[i] = mItems[parent];
            i = parent;
        }
        mItems[i] = c;
    }
    [[nodiscard]] std::size_t size() const noexcept { return mItems.size(); }
    // Drops every candidate `stale` says is out of date, in one linear pass:
    // far cheaper than popping them one by one at the top.
    template <class Stale> void removeIf(Stale&& stale) {
        mItems.erase(std::remove_if(mItems.begin(), mItems.end(), stale), mItems.end());
        heapify();
    }
    // Removes and returns the cheapest candidate; the heap must not be empty.
    Candidate pop() {
        const Candidate top = mItems.front();
        mItems.front() = mItems.back();
        mItems.pop_back();
        if (!mItems.empty()) {
            siftDown(0);
        }
        return top;
    }

private:
    void siftDown(std::size_t i) {
        const Candidate item = mItems[i];
        const std::size_t n = mItems.size();
        for (;;) {
            const std::size_t first = 4 * i + 1;
            if (first >= n) {
                break;
            }
            std::size_t best = first;
            const std::size_t last = std::min(first + 4, n);
            for (std::size_t c = first + 1; c < last; ++c) {
                if (mItems[c].cost < mItems[best].cost) {
                    best = c;
                }
            }
            if (!(mItems[best].cost < item.cost)) {
                break;
            }
            mItems[i] = mItems[best];
            i = best;
        }
        mItems[i] = item;
    }

    std::vector<Candidate> mItems;
};

// Smallest cosine between a triangle's normal before and after a collapse:
// cos(78°) rejects a fold long before the triangle could turn over.
constexpr double MIN_NORMAL_COSINE = 0.2;
// Twice the area below which a triangle counts as degenerate, relative to
// its longest side squared (as in measureMesh).
constexpr double DEGENERATE = 1e-10;

class Simplifier {
public:
    explicit Simplifier(const Mesh& mesh)
        : mPositions(mesh.vertexCount())
        , mQuadrics(mesh.vertexCount())
        , mFacesOf(mesh.vertexCount())
        , mVersion(mesh.vertexCount(), 0)
        , mLocked(mesh.vertexCount(), 0)
        , mVertexAlive(mesh.vertexCount(), 1) {
        for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
            mPositions[v] = glm::dvec3(mesh.positions[v]);
        }
        const std::size_t faceCount = mesh.triangleCount();
        mTriangles.resize(faceCount);
        mFaceAlive.assign(faceCount, 1);
        mAliveFaces = faceCount;
        for (std::size_t f = 0; f < faceCount; ++f) {
            auto& t = mTriangles[f];
            t = {mesh.indices[3 * f], mesh.indices[3 * f + 1], mesh.indices[3 * f + 2]};
            if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0]) {
                for (const std::uint32_t v : t) {
                    mLocked[v] = 1;
                }
            }
        }
        const detail::VertexFaces faces = detail::buildVertexFaces(mesh);
        const detail::VertexNeighbours neighbours = detail::buildVertexNeighbours(mesh, faces);
        for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
            const auto around = faces.of(v);
            mFacesOf[v].assign(around.begin(), around.end());
            for (std::size_t n = neighbours.begin(v); n < neighbours.end(v); ++n) {
                if (neighbours.faceCounts[n] != 2) {
                    mLocked[v] = 1;
                }
            }
            if (mLocked[v] == 0 && !singleFan(static_cast<std::uint32_t>(v))) {
                mLocked[v] = 1;
            }
        }
        mOriginalNormals.resize(faceCount, glm::vec3(0.0f));
        for (std::size_t f = 0; f < faceCount; ++f) {
            const auto& t = mTriangles[f];
            const glm::dvec3 n = glm::cross(mPositions[t[1]] - mPositions[t[0]],
                                            mPositions[t[2]] - mPositions[t[0]]);
            const double twiceArea = glm::length(n);
            if (!(twiceArea > 0.0)) {
                continue;
            }
            const glm::dvec3 unit = n / twiceArea;
            mOriginalNormals[f] = glm::vec3(unit);
            const Quadric q =
                Quadric::plane(unit, -glm::dot(unit, mPositions[t[0]]), 0.5 * twiceArea);
            for (const std::uint32_t v : t) {
                mQuadrics[v] += q;
            }
        }
    }

    void run(std::size_t target) {
        // A collapse refused now (a flip, the link condition) may become
        // possible once its neighbours have moved; only the candidates of
        // the moved vertex are renewed, so the heap is rebuilt when it runs
        // dry while collapses still happen (a few times: each pass gains less).
        constexpr int MAX_PASSES = 8;
        bool collapsedSinceBuild = true;
        for (int pass = 0; pass < MAX_PASSES && mAliveFaces > target && collapsedSinceBuild;
             ++pass) {
            buildHeap();
            collapsedSinceBuild = false;
            while (mAliveFaces > target && !mHeap.empty()) {
                // Every collapse leaves the candidates of its two vertices out
                // of date; once they outnumber the edges, drop them in bulk.
                // At most one candidate per edge between movable vertices is
                // current, and such edges have two triangles each, so a sweep
                // leaves at most 1.5 per triangle: sweeps stay far apart.
                if (mHeap.size() > 2 * mAliveFaces + 1024) {
                    mHeap.removeIf([this](const Candidate& c) { return stale(c); });
                }
                const Candidate c = mHeap.pop();
                if (stale(c)) {
                    continue;
                }
                glm::dvec3 position;
                bestPosition(c.u, c.v, position);
                if (collapse(c.u, c.v, position)) {
                    collapsedSinceBuild = true;
                }
            }
        }
    }

    [[nodiscard]] Mesh result() const {
        Mesh out;
        std::vector<std::uint32_t> remap(mPositions.size(), UNUSED);
        for (std::size_t f = 0; f < mTriangles.size(); ++f) {
            if (mFaceAlive[f] == 0) {
                continue;
            }
            for (const std::uint32_t v : mTriangles[f]) {
                if (remap[v] == UNUSED) {
                    remap[v] = static_cast<std::uint32_t>(out.positions.size());
                    out.positions.push_back(glm::vec3(mPositions[v]));
                }
                out.indices.push_back(remap[v]);
            }
        }
        computeVertexNormals(out);
        return out;
    }

private:
    static constexpr std::uint32_t UNUSED = 0xffffffffu;

    // Whether the triangles around v form one closed fan, consistently wound.
    [[nodiscard]] bool singleFan(std::uint32_t v) const {
        const auto& around = mFacesOf[v];
        if (around.size() < 3) {
            return false;
        }
        // Each triangle (v, a, b) counter-clockwise gives the link edge a -> b.
        std::vector<std::array<std::uint32_t, 2>> link;
        link.reserve(around.size());
        for (const std::uint32_t f : around) {
            const auto& t = mTriangles[f];
            const std::size_t at = t[0] == v ? 0 : (t[1] == v ? 1 : 2);
            link.push_back({t[(at + 1) % 3], t[(at + 2) % 3]});
        }
        std::uint32_t current = link[0][0];
        for (std::size_t step = 0; step < link.size(); ++step) {
            std::size_t found = link.size();
            for (std::size_t e = 0; e < link.size(); ++e) {
                if (link[e][0] == current) {
                    if (found != link.size()) {
                        return false; // two triangles leave the same neighbour
                    }
                    found = e;
                }
            }
            if (found == link.size()) {
                return false;
            }
            current = link[found][1];
            if (current == link[0][0] && step + 1 != link.size()) {
                return false; // a shorter cycle: more than one fan
            }
        }
        return current == link[0][0];
    }

    [[nodiscard]] bool stale(const Candidate& c) const noexcept {
        return mVertexAlive[c.u] == 0 || mVertexAlive[c.v] == 0 ||
               c.stamp != mVersion[c.u] + mVersion[c.v];
    }

    void collectNeighbours(std::uint32_t v, std::vector<std::uint32_t>& out) const {
        out.clear();
        for (const std::uint32_t f : mFacesOf[v]) {
            for (const std::uint32_t w : mTriangles[f]) {
                if (w != v) {
                    out.push_back(w);
                }
            }
        }
        std::sort(out.begin(), out.end());
        out.erase(std::unique(out.begin(), out.end()), out.end());
    }

    // The point of least quadric error for collapsing edge (u, v), and that
    // error: the solution of A x = -b when it is well conditioned and near
    // the edge, else the best of the ends and the midpoint.
    float bestPosition(std::uint32_t u, std::uint32_t v, glm::dvec3& best) const {
        const Quadric q = mQuadrics[u] + mQuadrics[v];
        const glm::dvec3 pu = mPositions[u];
        const glm::dvec3 pv = mPositions[v];
        const glm::dvec3 mid = 0.5 * (pu + pv);
        const double trace = q.a00 + q.a11 + q.a22;
        // Cofactors of the symmetric A.
        const double c00 = q.a11 * q.a22 - q.a12 * q.a12;
        const double c01 = q.a02 * q.a12 - q.a01 * q.a22;
        const double c02 = q.a01 * q.a12 - q.a02 * q.a11;
        const double c11 = q.a00 * q.a22 - q.a02 * q.a02;
        const double c12 = q.a01 * q.a02 - q.a00 * q.a12;
        const double c22 = q.a00 * q.a11 - q.a01 * q.a01;
        const double det = q.a00 * c00 + q.a01 * c01 + q.a02 * c02;
        if (trace > 0.0 && std::abs(det) > 1e-9 * trace * trace * trace) {
            const glm::dvec3 x = -glm::dvec3(c00 * q.b0 + c01 * q.b1 + c02 * q.b2,
                                             c01 * q.b0 + c11 * q.b1 + c12 * q.b2,
                                             c02 * q.b0 + c12 * q.b1 + c22 * q.b2) /
                                 det;
            const glm::dvec3 away = x - mid;
            const double edge = glm::dot(pu - pv, pu - pv);
            if (std::isfinite(x.x) && std::isfinite(x.y) && std::isfinite(x.z) &&
                glm::dot(away, away) <= 4.0 * edge) {
                best = x;
                return static_cast<float>(std::max(0.0, q.error(x)));
            }
        }
        best = mid;
        double error = q.error(mid);
        for (const glm::dvec3& p : {pu, pv}) {
            const double e = q.error(p);
            if (e < error) {
                error = e;
                best = p;
            }
        }
        return static_cast<float>(std::max(0.0, error));
    }

    void push(std::uint32_t u, std::uint32_t v) {
        if (mLocked[u] != 0 || mLocked[v] != 0) {
            return;
        }
        glm::dvec3 unused;
        const float cost = bestPosition(u, v, unused);
        mHeap.push({cost, u, v, mVersion[u] + mVersion[v]});
    }

    void buildHeap() {
        mHeap.clear();
        std::vector<std::uint32_t> ring;
        glm::dvec3 unused;
        for (std::uint32_t u = 0; u < mPositions.size(); ++u) {
            if (mVertexAlive[u] == 0 || mLocked[u] != 0) {
                continue;
            }
            collectNeighbours(u, ring);
            for (const std::uint32_t v : ring) {
                if (v > u && mLocked[v] == 0) {
                    mHeap.add({bestPosition(u, v, unused), u, v, mVersion[u] + mVersion[v]});
                }
            }
        }
        mHeap.heapify();
    }

    [[nodiscard]] static bool has(const std::array<std::uint32_t, 3>& t, std::uint32_t v) {
        return t[0] == v || t[1] == v || t[2] == v;
    }

    static void removeFace(std::vector<std::uint32_t>& faces, std::uint32_t f) {
        const auto it = std::find(faces.begin(), faces.end(), f);
        if (it != faces.end()) {
            *it = faces.back();
            faces.pop_back();
        }
    }

    // Whether moving the corner `moved` of triangle f to p keeps the triangle
    // turned by less than acos(MIN_NORMAL_COSINE), within 90° of its normal
    // in the input (a triangle keeps its identity through collapses, so
    // small turns cannot add up to a flip), and not degenerate. A triangle
    // degenerate already (coincident vertices of an iso-surface cut at a
    // voxel value) has no orientation to keep: it may stay degenerate, or
    // gain area facing the way the surface around does.
    [[nodiscard]] bool keepsOrientation(std::uint32_t f, std::uint32_t moved,
                                        const glm::dvec3& p) const {
        const auto& t = mTriangles[f];
        std::array<glm::dvec3, 3> before{};
        std::array<glm::dvec3, 3> after{};
        for (std::size_t i = 0; i < 3; ++i) {
            before[i] = mPositions[t[i]];
            after[i] = t[i] == moved ? p : before[i];
        }
        const auto twiceArea = [](const std::array<glm::dvec3, 3>& c, glm::dvec3& normal) {
            normal = glm::cross(c[1] - c[0], c[2] - c[0]);
            const double longest =
                std::max({glm::dot(c[1] - c[0], c[1] - c[0]), glm::dot(c[2] - c[1], c[2] - c[1]),
                          glm::dot(c[0] - c[2], c[0] - c[2])});
            const double length = glm::length(normal);
            return length > DEGENERATE * longest ? length : 0.0;
        };
        glm::dvec3 normalBefore;
        glm::dvec3 normalAfter;
        const double areaBefore = twiceArea(before, normalBefore);
        const double areaAfter = twiceArea(after, normalAfter);
        if (areaAfter > 0.0 && glm::dot(normalAfter, glm::dvec3(mOriginalNormals[f])) <= 0.0 &&
            mOriginalNormals[f] != glm::vec3(0.0f)) {
            return false;
        }
        if (areaBefore == 0.0) {
            return areaAfter == 0.0 || glm::dot(normalAfter, mRegionNormal) > 0.0;
        }
        return areaAfter > 0.0 &&
               glm::dot(normalAfter, normalBefore) >= MIN_NORMAL_COSINE * areaAfter * areaBefore;
    }

    // Collapses edge (u, v) into u at p when that keeps the surface a
    // manifold without flips; returns whether it did.
    bool collapse(std::uint32_t u, std::uint32_t v, const glm::dvec3& p) {
        const auto& facesU = mFacesOf[u];
        const auto& facesV = mFacesOf[v];
        std::array<std::uint32_t, 2> opposite{};
        std::size_t shared = 0;
        for (const std::uint32_t f : facesV) {
            const auto& t = mTriangles[f];
            if (has(t, u)) {
                if (shared == 2) {
                    return false;
                }
                opposite[shared++] =
                    t[0] != u && t[0] != v ? t[0] : (t[1] != u && t[1] != v ? t[1] : t[2]);
            }
        }
        if (shared != 2 || opposite[0] == opposite[1]) {
            return false;
        }
        // Link condition: u and v may share no neighbour but the two
        // opposite corners, else the collapse pinches the surface.
        collectNeighbours(u, mRingU);
        collectNeighbours(v, mRingV);
        std::size_t common = 0;
        for (std::size_t i = 0, j = 0; i < mRingU.size() && j < mRingV.size();) {
            if (mRingU[i] < mRingV[j]) {
                ++i;
            } else if (mRingV[j] < mRingU[i]) {
                ++j;
            } else {
                if (mRingU[i] != opposite[0] && mRingU[i] != opposite[1]) {
                    return false;
                }
                ++common;
                ++i;
                ++j;
            }
        }
        if (common != 2) {
            return false;
        }
        // Each opposite corner loses a neighbour, the new vertex has
        // deg u + deg v - 4: below three the surface would fold onto itself
        // (a tetrahedron collapsing into two triangles back to back).
        if (mFacesOf[opposite[0]].size() <= 3 || mFacesOf[opposite[1]].size() <= 3 ||
            mRingU.size() + mRingV.size() < 7) {
            return false;
        }
        mRegionNormal = glm::dvec3(0.0);
        for (const auto* around : {&facesU, &facesV}) {
            for (const std::uint32_t f : *around) {
                const auto& t = mTriangles[f];
                mRegionNormal += glm::cross(mPositions[t[1]] - mPositions[t[0]],
                                            mPositions[t[2]] - mPositions[t[0]]);
            }
        }
        for (const std::uint32_t f : facesU) {
            if (!has(mTriangles[f], v) && !keepsOrientation(f, u, p)) {
                return false;
            }
        }
        for (const std::uint32_t f : facesV) {
            if (!has(mTriangles[f], u) && !keepsOrientation(f, v, p)) {
                return false;
            }
        }

        std::vector<std::uint32_t> moved = std::move(mFacesOf[v]);
        mFacesOf[v].clear();
        auto& around = mFacesOf[u];
        for (const std::uint32_t f : moved) {
            auto& t = mTriangles[f];
            if (has(t, u)) {
                mFaceAlive[f] = 0;
                --mAliveFaces;
                removeFace(around, f);
                for (const std::uint32_t w : t) {
                    if (w != u && w != v) {
                        removeFace(mFacesOf[w], f);
                    }
                }
            } else {
                for (std::uint32_t& w : t) {
                    if (w == v) {
                        w = u;
                    }
                }
                around.push_back(f);
            }
        }
        mVertexAlive[v] = 0;
        mPositions[u] = p;
        mQuadrics[u] += mQuadrics[v];
        ++mVersion[u];
        ++mVersion[v];
        collectNeighbours(u, mRingU);
        for (const std::uint32_t w : mRingU) {
            push(std::min(u, w), std::max(u, w));
        }
        return true;
    }

    std::vector<glm::dvec3> mPositions;
    std::vector<Quadric> mQuadrics;
    std::vector<std::array<std::uint32_t, 3>> mTriangles;
    std::vector<std::uint8_t> mFaceAlive;
    std::vector<glm::vec3> mOriginalNormals; // unit, zero for a degenerate input triangle
    std::vector<std::vector<std::uint32_t>> mFacesOf;
    std::vector<std::uint32_t> mVersion;
    std::vector<std::uint8_t> mLocked;
    std::vector<std::uint8_t> mVertexAlive;
    CandidateHeap mHeap;
    std::size_t mAliveFaces = 0;
    std::vector<std::uint32_t> mRingU; // scratch, kept to avoid allocations
    std::vector<std::uint32_t> mRingV;
    glm::dvec3 mRegionNormal{0.0};
};

} // namespace

Mesh simplifyMesh(const Mesh& mesh, std::size_t targetTriangles) {
    detail::checkMeshInput(mesh, "simplifyMesh");
    if (mesh.triangleCount() <= targetTriangles) {
        return mesh;
    }
    Simplifier simplifier(mesh);
    simplifier.run(targetTriangles);
    return simplifier.result();
}

} // namespace marion
