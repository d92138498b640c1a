#include <marion/core/Error.h>
#include <marion/core/OpenGL.h>
#include <marion/render/GpuFibres.h>

#include <glm/geometric.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <string>

namespace marion {
namespace {

// Allocates immutable storage of `bytes` for `buffer` and maps it for one write.
void* mapForWriting(GLuint buffer, std::size_t bytes) {
    const auto size = static_cast<GLsizeiptr>(bytes);
    glNamedBufferStorage(buffer, size, nullptr, GL_MAP_WRITE_BIT);
    void* mapped =
        glMapNamedBufferRange(buffer, 0, size, GL_MAP_WRITE_BIT | GL_MAP_INVALIDATE_BUFFER_BIT);
    if (mapped == nullptr) {
        throw GlError("cannot map " + std::to_string(bytes) + " bytes of fibre storage");
    }
    return mapped;
}

// Writes `array` into a new immutable buffer, one paged block at a time.
template <class T> gl::Buffer uploadPaged(const PagedArray<T>& array) {
    gl::Buffer buffer;
    auto* out = static_cast<T*>(mapForWriting(buffer.id(), array.byteSize()));
    array.forEachBlock([out](std::span<const T> block, std::size_t first) {
        std::copy(block.begin(), block.end(), out + first);
    });
    glUnmapNamedBuffer(buffer.id());
    return buffer;
}

// The level-of-detail spacing of each vertex of one fibre (see GpuFibres.h):
// FLT_MAX at both ends, else 2^(t + 1) x the fibre's longest segment, t the
// trailing zero bits of the vertex's index in the fibre. The longest
// segment, not the mean, so that the bound holds for unevenly spaced
// centre-lines too.
void writeLodSpacings(const PagedArray<glm::vec3>& points, const FibreRange& range,
                      std::span<float> out) {
    double longest = 0.0;
    for (std::uint32_t i = 1; i < range.count; ++i) {
        const std::size_t at = std::size_t{range.first} + i;
        longest =
            std::max(longest, glm::distance(glm::dvec3(points[at]), glm::dvec3(points[at - 1])));
    }
    for (std::uint32_t i = 0; i < range.count; ++i) {
        if (i == 0 || i + 1 == range.count || !(longest > 0.0)) {
            out[i] = std::numeric_limits<float>::max();
            continue;
        }
        const double spacing = std::ldexp(longest, std::countr_zero(i) + 1);
        out[i] = static_cast<float>(
            std::min(spacing, static_cast<double>(std::numeric_limits<float>::max())));
    }
}

// Instances per draw call: instance counts are GLsizei, and a set may hold
// up to 2^32 vertices.
constexpr std::size_t MAX_INSTANCES_PER_DRAW = std::size_t{1} << 24;

} // namespace

GpuFibres::GpuFibres(const FibreSet& fibres)
    : mVertexCount(fibres.vertexCount())
    , mHasRadii(fibres.hasRadii() && fibres.vertexCount() > 0) {
    if (mVertexCount == 0) {
        return; // GL refuses zero-sized storage; drawImpostors() draws nothing
    }
    mCentres = uploadPaged(fibres.points());
    if (mHasRadii) {
        mRadii = uploadPaged(fibres.radii());
    }

    // The fibres tile the points in order, so the ids are written range by
    // range. Stored + 1 so that 0 marks an empty pixel in the id target; the
    // largest id saturates rather than wrapping to "empty".
    mFibreIds = gl::Buffer{};
    auto* ids = static_cast<std::uint32_t*>(
        mapForWriting(mFibreIds.id(), mVertexCount * sizeof(std::uint32_t)));
    for (const FibreRange& range : fibres.fibres()) {
        const std::uint32_t stored =
            range.id == std::numeric_limits<std::uint32_t>::max() ? range.id : range.id + 1;
        std::fill_n(ids + range.first, range.count, stored);
    }
    glUnmapNamedBuffer(mFibreIds.id());

    // Arc length along each polyline, so that the normal blur can tell a
    // fibre's neighbouring parts from parts that only meet on screen. Summed
    // in double: a float sum drifts over long fibres.
    const PagedArray<glm::vec3>& points = fibres.points();
    mArcLengths = gl::Buffer{};
    auto* arcs = static_cast<float*>(mapForWriting(mArcLengths.id(), mVertexCount * sizeof(float)));
    for (const FibreRange& range : fibres.fibres()) {
        double arc = 0.0;
        for (std::uint32_t i = 0; i < range.count; ++i) {
            const std::size_t at = std::size_t{range.first} + i;
            if (i > 0) {
                arc += glm::distance(glm::dvec3(points[at]), glm::dvec3(points[at - 1]));
            }
            arcs[at] = static_cast<float>(arc);
        }
    }
    glUnmapNamedBuffer(mArcLengths.id());

    mLodSpacings = gl::Buffer{};
    auto* lod = static_cast<float*>(mapForWriting(mLodSpacings.id(), mVertexCount * sizeof(float)));
    for (const FibreRange& range : fibres.fibres()) {
        writeLodSpacings(points, range, std::span<float>(lod + range.first, range.count));
    }
    glUnmapNamedBuffer(mLodSpacings.id());

    mVertexArray = gl::VertexArray{};
    const GLuint vao = mVertexArray.id();
    glVertexArrayVertexBuffer(vao, 0, mCentres.id(), 0, sizeof(glm::vec3));
    glVertexArrayBindingDivisor(vao, 0, 1);
    glEnableVertexArrayAttrib(vao, 0);
    glVertexArrayAttribFormat(vao, 0, 3, GL_FLOAT, GL_FALSE, 0);
    glVertexArrayAttribBinding(vao, 0, 0);
    if (mHasRadii) {
        glVertexArrayVertexBuffer(vao, 1, mRadii.id(), 0, sizeof(float));
        glVertexArrayBindingDivisor(vao, 1, 1);
        glEnableVertexArrayAttrib(vao, 1);
        glVertexArrayAttribFormat(vao, 1, 1, GL_FLOAT, GL_FALSE, 0);
        glVertexArrayAttribBinding(vao, 1, 1);
    }
    glVertexArrayVertexBuffer(vao, 2, mFibreIds.id(), 0, sizeof(std::uint32_t));
    glVertexArrayBindingDivisor(vao, 2, 1);
    glEnableVertexArrayAttrib(vao, 2);
    glVertexArrayAttribIFormat(vao, 2, 1, GL_UNSIGNED_INT, 0);
    glVertexArrayAttribBinding(vao, 2, 2);
    glVertexArrayVertexBuffer(vao, 3, mArcLengths.id(), 0, sizeof(float));
    glVertexArrayBindingDivisor(vao, 3, 1);
    glEnableVertexArrayAttrib(vao, 3);
    glVertexArrayAttribFormat(vao, 3, 1, GL_FLOAT, GL_FALSE, 0);
    glVertexArrayAttribBinding(vao, 3, 3);
    glVertexArrayVertexBuffer(vao, 4, mLodSpacings.id(), 0, sizeof(float));
    glVertexArrayBindingDivisor(vao, 4, 1);
    glEnableVertexArrayAttrib(vao, 4);
    glVertexArrayAttribFormat(vao, 4, 1, GL_FLOAT, GL_FALSE, 0);
    glVertexArrayAttribBinding(vao, 4, 4);
}

void GpuFibres::drawImpostors() const {
    if (mVertexCount == 0) {
        return;
    }
    glBindVertexArray(mVertexArray.id());
    for (std::size_t first = 0; first < mVertexCount; first += MAX_INSTANCES_PER_DRAW) {
        const std::size_t count = std::min(MAX_INSTANCES_PER_DRAW, mVertexCount - first);
        glDrawArraysInstancedBaseInstance(GL_TRIANGLE_STRIP, 0, 4, static_cast<GLsizei>(count),
                                          static_cast<GLuint>(first));
    }
    glBindVertexArray(0);
}

} // namespace marion
