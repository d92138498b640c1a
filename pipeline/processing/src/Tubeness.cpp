#include <marion/core/Error.h>
#include <marion/core/Parallel.h>
#include <marion/processing/ConnectedComponents.h>
#include <marion/processing/DistanceTransform.h>
#include <marion/processing/Gaussian.h>
#include <marion/processing/Threshold.h>
#include <marion/processing/Tubeness.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <numbers>

namespace marion {
namespace {

// Eigenvalues of the symmetric matrix [[a, d, e], [d, b, f], [e, f, c]],
// sorted by magnitude (Smith 1961's closed form, in double).
std::array<double, 3> eigenvalues(double a, double b, double c, double d, double e, double f) {
    const double p1 = d * d + e * e + f * f;
    std::array<double, 3> l{};
    if (p1 <= 1e-30 * (a * a + b * b + c * c) || p1 == 0.0) {
        l = {a, b, c};
    } else {
        const double q = (a + b + c) / 3.0;
        const double p2 = (a - q) * (a - q) + (b - q) * (b - q) + (c - q) * (c - q) + 2.0 * p1;
        const double p = std::sqrt(p2 / 6.0);
        const double ba = (a - q) / p, bb = (b - q) / p, bc = (c - q) / p;
        const double bd = d / p, be = e / p, bf = f / p;
        const double det =
            ba * (bb * bc - bf * bf) - bd * (bd * bc - bf * be) + be * (bd * bf - bb * be);
        const double r = std::clamp(det / 2.0, -1.0, 1.0);
        const double phi = std::acos(r) / 3.0;
        l[0] = q + 2.0 * p * std::cos(phi);
        l[2] = q + 2.0 * p * std::cos(phi + 2.0 * std::numbers::pi / 3.0);
        l[1] = 3.0 * q - l[0] - l[2];
    }
    std::sort(l.begin(), l.end(), [](double x, double y) { return std::abs(x) < std::abs(y); });
    return l;
}

} // namespace

Volume tubeness(const Volume& volume, float scaleUm, const Volume* where) {
    if (!std::isfinite(scaleUm) || scaleUm <= 0.0f) {
        throw DataError("tubeness: the scale must be finite and positive, not " +
                        std::to_string(scaleUm));
    }
    if (where != nullptr && where->dims() != volume.dims()) {
        throw DataError("tubeness: the voxels to evaluate have other dimensions than the volume");
    }
    const Volume smooth = gaussianBlur(volume, glm::vec3(scaleUm));
    const PagedArray<float>& f = smooth.voxels<float>();
    const glm::ivec3 n = volume.dims();
    const glm::dvec3 h(volume.voxelSizeUm());
    const std::size_t sx = 1, sy = std::size_t(n.x), sz = std::size_t(n.x) * std::size_t(n.y);

    Volume out(n, VoxelType::Float32, volume.voxelSizeUm(), volume.originUm());
    PagedArray<float>& v = out.voxels<float>();
    const auto evaluated = [&](int x, int y, int z) {
        return where == nullptr || where->valueAt(x, y, z) != 0.0f;
    };
    const auto hessian = [&](int x, int y, int z) {
        const std::size_t i = volume.index(x, y, z);
        const auto at = [&](std::size_t j) {
            return double(f[j]);
        };
        const int xm = x > 0 ? -1 : 0, xp = x + 1 < n.x ? 1 : 0;
        const int ym = y > 0 ? -1 : 0, yp = y + 1 < n.y ? 1 : 0;
        const int zm = z > 0 ? -1 : 0, zp = z + 1 < n.z ? 1 : 0;
        const auto off = [&](int dx, int dy, int dz) {
            return std::size_t(std::ptrdiff_t(i) + dx * std::ptrdiff_t(sx) +
                               dy * std::ptrdiff_t(sy) + dz * std::ptrdiff_t(sz));
        };
        const double c0 = at(i);
        // Second differences; at a border the missing neighbour is the voxel
        // itself (zero-flux), so a plate touching the stack's edge is still flat.
        const double hxx = (at(off(xp, 0, 0)) - 2.0 * c0 + at(off(xm, 0, 0))) / (h.x * h.x);
        const double hyy = (at(off(0, yp, 0)) - 2.0 * c0 + at(off(0, ym, 0))) / (h.y * h.y);
        const double hzz = (at(off(0, 0, zp)) - 2.0 * c0 + at(off(0, 0, zm))) / (h.z * h.z);
        const auto cross = [&](int a1, int a2, int b1, int b2, int da, int db, double ha,
                               double hb) {
            // d2f / da db by central differences over the available steps.
            int p[3] = {0, 0, 0};
            int q[3] = {0, 0, 0};
            p[da] = a2;
            p[db] = b2;
            const double fpp = at(off(p[0], p[1], p[2]));
            p[db] = b1;
            const double fpm = at(off(p[0], p[1], p[2]));
            q[da] = a1;
            q[db] = b2;
            const double fmp = at(off(q[0], q[1], q[2]));
            q[db] = b1;
            const double fmm = at(off(q[0], q[1], q[2]));
            const double span = double(a2 - a1) * ha * double(b2 - b1) * hb;
            return span == 0.0 ? 0.0 : (fpp - fpm - fmp + fmm) / span;
        };
        const double hxy = cross(xm, xp, ym, yp, 0, 1, h.x, h.y);
        const double hxz = cross(xm, xp, zm, zp, 0, 2, h.x, h.z);
        const double hyz = cross(ym, yp, zm, zp, 1, 2, h.y, h.z);
        return eigenvalues(hxx, hyy, hzz, hxy, hxz, hyz);
    };

    // Frangi's third factor against a strength c fixed by the contrast the
    // volume has: a line of a hundredth of the volume's range at this scale.
    // Flat regions (noise, rounding in a constant volume) score 0.
    const ValueRange range = volume.valueRange();
    const double contrast = range.max - range.min;
    if (!(contrast > 0.0)) {
        return out;
    }
    const double sigma2 = double(scaleUm) * double(scaleUm);
    const double c = 0.01 * contrast / sigma2;
    detail::parallelFor(std::size_t(n.z), [&](std::size_t z0, std::size_t z1) {
        for (int z = int(z0); z < int(z1); ++z) {
            for (int y = 0; y < n.y; ++y) {
                for (int x = 0; x < n.x; ++x) {
                    if (!evaluated(x, y, z)) {
                        continue;
                    }
                    const auto l = hessian(x, y, z);
                    if (!(l[1] < 0.0 && l[2] < 0.0)) {
                        continue;
                    }
                    const double ra = std::abs(l[1]) / std::abs(l[2]);
                    const double rb = std::abs(l[0]) / std::sqrt(std::abs(l[1] * l[2]));
                    const double s2 = l[0] * l[0] + l[1] * l[1] + l[2] * l[2];
                    const double value = (1.0 - std::exp(-2.0 * ra * ra)) *
                                         std::exp(-2.0 * rb * rb) *
                                         (1.0 - std::exp(-s2 / (2.0 * c * c)));
                    v[volume.index(x, y, z)] = static_cast<float>(value);
                }
            }
        }
    });
    return out;
}

Volume keepTubes(const Volume& mask, const Volume& tubenessField, float minimum, float reachUm,
                 std::size_t minCoreVoxels) {
    if (tubenessField.dims() != mask.dims()) {
        throw DataError("keepTubes: the tubeness has other dimensions than the mask");
    }
    Volume core(mask.dims(), VoxelType::UInt8, mask.voxelSizeUm(), mask.originUm());
    PagedArray<std::uint8_t>& c = core.voxels<std::uint8_t>();
    const PagedArray<float>& t = tubenessField.voxels<float>();
    std::size_t cores = 0;
    mask.visit([&](const auto& m) {
        for (std::size_t i = 0; i < m.size(); ++i) {
            if (m[i] != 0 && t[i] >= minimum) {
                c[i] = 1;
                ++cores;
            }
        }
    });
    if (minCoreVoxels > 1 && cores > 0) {
        // A speck of line-like noise in a plate is no tube.
        core = removeSmallComponents(core, minCoreVoxels, Connectivity::Full26);
        cores = countNonZero(core);
    }
    Volume kept(mask.dims(), VoxelType::UInt8, mask.voxelSizeUm(), mask.originUm());
    kept.setName(mask.name());
    if (cores == 0) {
        return kept;
    }
    const Volume distance = distanceToMask(core);
    const PagedArray<float>& d = distance.voxels<float>();
    PagedArray<std::uint8_t>& k = kept.voxels<std::uint8_t>();
    mask.visit([&](const auto& m) {
        for (std::size_t i = 0; i < m.size(); ++i) {
            k[i] = m[i] != 0 && d[i] <= reachUm ? 1 : 0;
        }
    });
    return kept;
}

} // namespace marion
