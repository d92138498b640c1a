#include <marion/core/Error.h>
#include <marion/gl/OpenGL.h>
#include <marion/render/GpuVolume.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

namespace marion {
namespace {

// Voxels staged per glTextureSubImage3D call: one PagedArray block's worth,
// so an upload never holds more than a few MiB besides the volume itself.
constexpr std::size_t SLAB_BYTES = std::size_t{4} << 20;

struct TexelFormat {
    GLenum internal;
    GLenum type;
};

TexelFormat texelFormat(VoxelType type) {
    switch (type) {
    case VoxelType::UInt8:
        return {GL_R8, GL_UNSIGNED_BYTE};
    case VoxelType::UInt16:
        return {GL_R16, GL_UNSIGNED_SHORT};
    case VoxelType::Float32:
        return {GL_R32F, GL_FLOAT};
    }
    return {GL_NONE, GL_NONE};
}

std::string describe(const std::string& name, glm::ivec3 dims) {
    const std::string shape =
        std::to_string(dims.x) + " x " + std::to_string(dims.y) + " x " + std::to_string(dims.z);
    return (name.empty() ? std::string("volume") : "volume \"" + name + "\"") + " of " + shape +
           " voxels";
}

// Minimum and maximum of the finite values, or nullopt-like {+inf, -inf}
// when there are none.
template <class T> ValueRange finiteRange(const PagedArray<T>& voxels) noexcept {
    double low = std::numeric_limits<double>::infinity();
    double high = -low;
    voxels.forEachBlock([&](std::span<const T> block, std::size_t) {
        for (const T value : block) {
            if constexpr (std::is_floating_point_v<T>) {
                if (!std::isfinite(value)) {
                    continue;
                }
            }
            low = std::min(low, static_cast<double>(value));
            high = std::max(high, static_cast<double>(value));
        }
    });
    return {low, high};
}

// Maps stored values to normalised texels: a table for the integer types
// (at most 65536 entries, so conversion costs a load per voxel), arithmetic
// in double for floats.
template <class T> class Normaliser {
public:
    explicit Normaliser(ValueRange range)
        : mMin(range.min)
        , mScale(1.0 / (range.max - range.min)) {
        if constexpr (!std::is_floating_point_v<T>) {
            constexpr double TOP = std::numeric_limits<T>::max();
            mTable.resize(std::size_t{std::numeric_limits<T>::max()} + 1);
            for (std::size_t v = 0; v < mTable.size(); ++v) {
                const double unit = std::clamp((static_cast<double>(v) - mMin) * mScale, 0.0, 1.0);
                mTable[v] = static_cast<T>(std::lround(unit * TOP));
            }
        }
    }
    void apply(std::span<T> values) const noexcept {
        for (T& value : values) {
            if constexpr (std::is_floating_point_v<T>) {
                // NaN reads as empty, infinities as the ends of the range.
                const double unit =
                    std::isnan(value) ? 0.0 : (static_cast<double>(value) - mMin) * mScale;
                value = static_cast<T>(std::clamp(unit, 0.0, 1.0));
            } else {
                value = mTable[value];
            }
        }
    }

private:
    double mMin;
    double mScale;
    std::vector<T> mTable;
};

// Uploads `voxels` slab by slab: whole slices when a slice fits SLAB_BYTES,
// else runs of rows of one slice.
template <class T>
void uploadSlabs(GLuint texture, const PagedArray<T>& voxels, glm::ivec3 dims, GLenum type,
                 const Normaliser<T>& normaliser) {
    const auto width = static_cast<std::size_t>(dims.x);
    const std::size_t rowBytes = width * sizeof(T);
    const std::size_t sliceRows = static_cast<std::size_t>(dims.y);
    const std::size_t rowsPerSlab = std::max<std::size_t>(1, SLAB_BYTES / rowBytes);
    const bool wholeSlices = rowsPerSlab >= sliceRows;
    // Never more slices than the volume has: a tiny volume stages only itself.
    const std::size_t slicesPerSlab =
        wholeSlices ? std::min(rowsPerSlab / sliceRows, static_cast<std::size_t>(dims.z)) : 1;
    std::vector<T> staging(wholeSlices ? slicesPerSlab * sliceRows * width
                                       : std::min(rowsPerSlab, sliceRows) * width);

    glBindBuffer(GL_PIXEL_UNPACK_BUFFER, 0);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glPixelStorei(GL_UNPACK_ROW_LENGTH, 0);
    glPixelStorei(GL_UNPACK_IMAGE_HEIGHT, 0);
    glPixelStorei(GL_UNPACK_SKIP_PIXELS, 0);
    glPixelStorei(GL_UNPACK_SKIP_ROWS, 0);
    glPixelStorei(GL_UNPACK_SKIP_IMAGES, 0);
    for (int z = 0; z < dims.z;) {
        const int depth = wholeSlices ? std::min(static_cast<int>(slicesPerSlab), dims.z - z) : 1;
        for (int y = 0; y < dims.y;) {
            const int rows =
                wholeSlices ? dims.y : std::min(static_cast<int>(rowsPerSlab), dims.y - y);
            const std::size_t first =
                (static_cast<std::size_t>(z) * sliceRows + static_cast<std::size_t>(y)) * width;
            const std::span<T> slab(staging.data(), static_cast<std::size_t>(depth) *
                                                        static_cast<std::size_t>(rows) * width);
            voxels.copyTo(first, slab);
            normaliser.apply(slab);
            glTextureSubImage3D(texture, 0, 0, y, z, dims.x, rows, depth, GL_RED, type,
                                slab.data());
            y += rows;
        }
        z += depth;
    }
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4); // GL's default, which other uploads may assume
}

} // namespace

void GpuVolume::checkTextureLimit(glm::ivec3 dims, int maxTextureSize, const std::string& name) {
    if (dims.x > maxTextureSize || dims.y > maxTextureSize || dims.z > maxTextureSize) {
        throw GlError(describe(name, dims) + " does not fit one 3D texture: this device allows " +
                      std::to_string(maxTextureSize) +
                      " voxels per side (GL_MAX_3D_TEXTURE_SIZE); crop or down-sample it");
    }
}

ValueRange GpuVolume::normalisationRange(const Volume& volume) noexcept {
    ValueRange range = volume.visit([](const auto& voxels) { return finiteRange(voxels); });
    if (!(range.min <= range.max)) {
        return {0.0, 1.0}; // no finite value at all
    }
    if (range.min == range.max) {
        const double c = range.min;
        range = {std::min(0.0, c), std::max(0.0, c)};
        if (range.min == range.max) {
            range.max = 1.0;
        }
    }
    return range;
}

GpuVolume::GpuVolume(const Volume& volume)
    : mRange(normalisationRange(volume))
    , mType(volume.type())
    , mDims(volume.dims())
    , mVoxelSizeUm(volume.voxelSizeUm())
    , mBoxMinUm(volume.originUm() - 0.5f * volume.voxelSizeUm())
    , mBoxMaxUm(volume.originUm() + (glm::vec3(volume.dims()) - 0.5f) * volume.voxelSizeUm()) {
    GLint maxSize = 0;
    glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &maxSize);
    checkTextureLimit(mDims, maxSize, volume.name());

    const TexelFormat format = texelFormat(mType);
    mTexture = gl::Texture{GL_TEXTURE_3D};
    const GLuint id = mTexture.id();
    glTextureStorage3D(id, 1, format.internal, mDims.x, mDims.y, mDims.z);
    if (glGetError() == GL_OUT_OF_MEMORY) {
        throw GlError(describe(volume.name(), mDims) + " (" +
                      std::to_string(volume.byteSize() >> 20) +
                      " MiB) does not fit in GPU memory: the driver reports GL_OUT_OF_MEMORY");
    }
    mByteSize = volume.byteSize();
    glTextureParameteri(id, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTextureParameteri(id, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTextureParameteri(id, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTextureParameteri(id, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glTextureParameteri(id, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
    glTextureParameteri(id, GL_TEXTURE_MAX_LEVEL, 0);
    const std::string label = "volume " + volume.name();
    glObjectLabel(GL_TEXTURE, id, static_cast<GLsizei>(label.size()), label.c_str());

    volume.visit([&](const auto& voxels) {
        using T = typename std::decay_t<decltype(voxels)>::value_type;
        uploadSlabs(id, voxels, mDims, format.type, Normaliser<T>(mRange));
    });
}

} // namespace marion
