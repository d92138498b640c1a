#include <marion/core/Error.h>
#include <marion/gl/OpenGL.h>
#include <marion/render/GpuFibres.h>
#include <marion/render/ScreenFootprint.h>
#include <marion/render/SphereRuns.h>

#include <glm/geometric.hpp>
#include <glm/vec4.hpp>

#include <algorithm>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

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
    mCentreBounds = clusterBounds(fibres.points());

    // Centre and radius side by side: the impostor shader reads both of
    // each sphere of a run (a vec3 array would be padded to 16 bytes anyway).
    mSpheres = gl::Buffer{};
    auto* spheres =
        static_cast<glm::vec4*>(mapForWriting(mSpheres.id(), mVertexCount * sizeof(glm::vec4)));
    fibres.points().forEachBlock([&](std::span<const glm::vec3> block, std::size_t first) {
        for (std::size_t i = 0; i < block.size(); ++i) {
            spheres[first + i] = glm::vec4(block[i], 0.0f);
        }
    });
    if (mHasRadii) {
        fibres.radii().forEachBlock([&](std::span<const float> block, std::size_t first) {
            for (std::size_t i = 0; i < block.size(); ++i) {
                spheres[first + i].w = block[i];
                mMaxRadius = std::max(mMaxRadius, block[i]);
            }
        });
    }
    glUnmapNamedBuffer(mSpheres.id());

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

    const std::vector<SphereRun> runs = buildSphereRuns(fibres);
    mRunCount = runs.size();
    mRuns = gl::Buffer{};
    glNamedBufferStorage(mRuns.id(), static_cast<GLsizeiptr>(runs.size() * sizeof(SphereRun)),
                         runs.data(), 0);

    // The impostors fetch everything from the storage buffers; core
    // profiles still draw only with a vertex array bound.
    mVertexArray = gl::VertexArray{};
}

void GpuFibres::drawImpostors(int firstRunLocation) const {
    if (mRunCount == 0) {
        return;
    }
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, SPHERES_BINDING, mSpheres.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, ARC_LENGTHS_BINDING, mArcLengths.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, RUNS_BINDING, mRuns.id());
    glBindVertexArray(mVertexArray.id());
    for (std::size_t first = 0; first < mRunCount; first += MAX_INSTANCES_PER_DRAW) {
        const std::size_t count = std::min(MAX_INSTANCES_PER_DRAW, mRunCount - first);
        glUniform1ui(firstRunLocation, static_cast<GLuint>(first));
        glDrawArraysInstanced(GL_TRIANGLE_STRIP, 0, 4, static_cast<GLsizei>(count));
    }
    glBindVertexArray(0);
    for (const GLuint binding : {SPHERES_BINDING, ARC_LENGTHS_BINDING, RUNS_BINDING}) {
        glBindBufferBase(GL_SHADER_STORAGE_BUFFER, binding, 0);
    }
}

} // namespace marion
