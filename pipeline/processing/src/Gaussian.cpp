#include <marion/core/Error.h>
#include <marion/core/Parallel.h>
#include <marion/processing/Gaussian.h>

#include <cmath>
#include <string>
#include <vector>

namespace marion {
namespace {

// Sampled, unnormalised Gaussian weights w[0..radius]; the border-aware
// convolution normalises by the weights that fall inside the volume.
std::vector<float> kernel(double sigmaVoxels, double truncate, int length) {
    const int radius =
        std::min(static_cast<int>(std::ceil(truncate * sigmaVoxels)), std::max(0, length - 1));
    std::vector<float> weights(static_cast<std::size_t>(radius) + 1);
    for (int k = 0; k <= radius; ++k) {
        weights[static_cast<std::size_t>(k)] =
            static_cast<float>(std::exp(-0.5 * (k * k) / (sigmaVoxels * sigmaVoxels)));
    }
    return weights;
}

// One contiguous line. The loop over positions is innermost, so it
// vectorises; positions whose kernel reaches past an end take the border path.
void convolveRow(const float* data, float* out, int length, const std::vector<float>& weights,
                 const std::vector<float>& norm) {
    const int radius = static_cast<int>(weights.size()) - 1;
    const auto n = static_cast<std::size_t>(length);
    for (std::size_t i = 0; i < n; ++i) {
        out[i] = weights[0] * data[i];
    }
    for (int k = 1; k <= radius; ++k) {
        const float w = weights[static_cast<std::size_t>(k)];
        const auto kk = static_cast<std::size_t>(k);
        for (std::size_t i = 0; i < n; ++i) {
            if (i >= kk && i + kk < n) {
                out[i] += w * (data[i - kk] + data[i + kk]);
            } else {
                out[i] +=
                    w * ((i >= kk ? data[i - kk] : 0.0f) + (i + kk < n ? data[i + kk] : 0.0f));
            }
        }
    }
    for (std::size_t i = 0; i < n; ++i) {
        out[i] *= norm[i];
    }
}

// 1 / (sum of the weights that fall inside a line of `length`) per position.
std::vector<float> borderNorm(int length, const std::vector<float>& weights) {
    const int radius = static_cast<int>(weights.size()) - 1;
    std::vector<float> norm(static_cast<std::size_t>(length));
    for (int i = 0; i < length; ++i) {
        double sum = 0.0;
        for (int k = -radius; k <= radius; ++k) {
            if (i + k >= 0 && i + k < length) {
                sum += static_cast<double>(weights[static_cast<std::size_t>(std::abs(k))]);
            }
        }
        norm[static_cast<std::size_t>(i)] = static_cast<float>(1.0 / sum);
    }
    return norm;
}

// Convolves `count` interleaved lines of `length` samples: sample i of line l
// is at data[l + i * count] (count == 1 is one contiguous line; count == width
// filters every column of a slice at once, which vectorises over the lines).
void convolveLines(const float* data, float* out, int length, std::size_t count,
                   const std::vector<float>& weights) {
    const int radius = static_cast<int>(weights.size()) - 1;
    const std::vector<float> norm = borderNorm(length, weights);
    for (int i = 0; i < length; ++i) {
        float* target = out + static_cast<std::size_t>(i) * count;
        const float w0 = weights[0];
        const float* centre = data + static_cast<std::size_t>(i) * count;
        for (std::size_t l = 0; l < count; ++l) {
            target[l] = w0 * centre[l];
        }
        for (int k = 1; k <= radius; ++k) {
            const float w = weights[static_cast<std::size_t>(k)];
            const bool hasLow = i - k >= 0;
            const bool hasHigh = i + k < length;
            const float* low = data + static_cast<std::size_t>(i - (hasLow ? k : 0)) * count;
            const float* high = data + static_cast<std::size_t>(i + (hasHigh ? k : 0)) * count;
            if (hasLow && hasHigh) {
                for (std::size_t l = 0; l < count; ++l) {
                    target[l] += w * (low[l] + high[l]);
                }
            } else if (hasLow) {
                for (std::size_t l = 0; l < count; ++l) {
                    target[l] += w * low[l];
                }
            } else if (hasHigh) {
                for (std::size_t l = 0; l < count; ++l) {
                    target[l] += w * high[l];
                }
            }
        }
        const float n = norm[static_cast<std::size_t>(i)];
        for (std::size_t l = 0; l < count; ++l) {
            target[l] *= n;
        }
    }
}

} // namespace

Volume gaussianBlur(const Volume& volume, glm::vec3 sigmaUm, const GaussianOptions& options) {
    for (int axis = 0; axis < 3; ++axis) {
        if (!std::isfinite(sigmaUm[axis]) || sigmaUm[axis] < 0.0f) {
            throw DataError("Gaussian sigma must be finite and non-negative, not " +
                            std::to_string(sigmaUm[axis]) + " µm");
        }
    }
    if (!(options.truncate > 0.0) || !std::isfinite(options.truncate)) {
        throw DataError("Gaussian truncation must be a positive number of sigmas");
    }
    Volume out = volume.toFloat();
    const glm::ivec3 dims = out.dims();
    const glm::vec3 voxel = out.voxelSizeUm();
    PagedArray<float>& voxels = out.voxels<float>();
    const auto nx = static_cast<std::size_t>(dims.x);
    const auto ny = static_cast<std::size_t>(dims.y);
    const auto nz = static_cast<std::size_t>(dims.z);
    const std::size_t slice = nx * ny;

    const auto weightsFor = [&](int axis) -> std::vector<float> {
        const double sigmaVoxels =
            static_cast<double>(sigmaUm[axis]) / static_cast<double>(voxel[axis]);
        if (sigmaVoxels < 0.01) {
            return {};
        }
        return kernel(sigmaVoxels, options.truncate, dims[axis]);
    };

    // x and y within each z-slice: the slice is copied out once, filtered
    // along x row by row and along y as interleaved columns, and written back.
    const std::vector<float> wx = weightsFor(0);
    const std::vector<float> wy = weightsFor(1);
    if (wx.size() > 1 || wy.size() > 1) {
        const std::vector<float> normX =
            wx.size() > 1 ? borderNorm(dims.x, wx) : std::vector<float>();
        detail::parallelFor(nz, [&](std::size_t z0, std::size_t z1) {
            std::vector<float> a(slice);
            std::vector<float> b(slice);
            for (std::size_t z = z0; z < z1; ++z) {
                voxels.copyTo(z * slice, a);
                if (wx.size() > 1) {
                    for (std::size_t y = 0; y < ny; ++y) {
                        convolveRow(a.data() + y * nx, b.data() + y * nx, dims.x, wx, normX);
                    }
                    std::swap(a, b);
                }
                if (wy.size() > 1) {
                    convolveLines(a.data(), b.data(), dims.y, nx, wy);
                    std::swap(a, b);
                }
                voxels.copyFrom(z * slice, a);
            }
        });
    }

    // z: for each row y, the x-by-z plane is gathered, filtered as
    // interleaved lines along z and scattered back.
    const std::vector<float> wz = weightsFor(2);
    if (wz.size() > 1) {
        detail::parallelFor(ny, [&](std::size_t y0, std::size_t y1) {
            std::vector<float> a(nx * nz);
            std::vector<float> b(nx * nz);
            for (std::size_t y = y0; y < y1; ++y) {
                for (std::size_t z = 0; z < nz; ++z) {
                    voxels.copyTo(z * slice + y * nx, std::span<float>(a.data() + z * nx, nx));
                }
                convolveLines(a.data(), b.data(), dims.z, nx, wz);
                for (std::size_t z = 0; z < nz; ++z) {
                    voxels.copyFrom(z * slice + y * nx,
                                    std::span<const float>(b.data() + z * nx, nx));
                }
            }
        });
    }
    return out;
}

} // namespace marion
