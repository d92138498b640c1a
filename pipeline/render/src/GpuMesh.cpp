#include <marion/core/Error.h>
#include <marion/gl/OpenGL.h>
#include <marion/render/GpuMesh.h>
#include <marion/render/ScreenFootprint.h>

#include <algorithm>
#include <cstddef>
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
        throw GlError("cannot map " + std::to_string(bytes) + " bytes of mesh storage");
    }
    return mapped;
}

} // namespace

GpuMesh::GpuMesh(const Mesh& mesh)
    : mIndexCount(mesh.indices.size())
    , mBounds(mesh.bounds())
    , mClusterBounds(marion::clusterBounds(mesh.positions)) {
    mesh.validate();
    if (mesh.normals.empty()) {
        throw DataError("mesh has no normals; compute them before uploading");
    }
    if (mesh.indices.empty()) {
        throw DataError("mesh has no triangles");
    }
    mWinding = closedWinding(mesh);
    struct Vertex {
        glm::vec3 position;
        glm::vec3 normal;
    };
    // The mesh is paged: write it into mapped immutable storage block by
    // block instead of gathering one contiguous copy first.
    mVertices = gl::Buffer{};
    const std::size_t vertexCount = mesh.positions.size();
    auto* vertices =
        static_cast<Vertex*>(mapForWriting(mVertices.id(), vertexCount * sizeof(Vertex)));
    mesh.positions.forEachBlock([&](std::span<const glm::vec3> block, std::size_t first) {
        for (std::size_t i = 0; i < block.size(); ++i) {
            vertices[first + i] = {block[i], mesh.normals[first + i]};
        }
    });
    glUnmapNamedBuffer(mVertices.id());

    mIndices = gl::Buffer{};
    auto* indices = static_cast<std::uint32_t*>(
        mapForWriting(mIndices.id(), mesh.indices.size() * sizeof(std::uint32_t)));
    mesh.indices.forEachBlock([indices](std::span<const std::uint32_t> block, std::size_t first) {
        std::copy(block.begin(), block.end(), indices + first);
    });
    glUnmapNamedBuffer(mIndices.id());

    mVertexArray = gl::VertexArray{};
    const GLuint vao = mVertexArray.id();
    glVertexArrayVertexBuffer(vao, 0, mVertices.id(), 0, sizeof(Vertex));
    glVertexArrayElementBuffer(vao, mIndices.id());
    glEnableVertexArrayAttrib(vao, 0);
    glVertexArrayAttribFormat(vao, 0, 3, GL_FLOAT, GL_FALSE, offsetof(Vertex, position));
    glVertexArrayAttribBinding(vao, 0, 0);
    glEnableVertexArrayAttrib(vao, 1);
    glVertexArrayAttribFormat(vao, 1, 3, GL_FLOAT, GL_FALSE, offsetof(Vertex, normal));
    glVertexArrayAttribBinding(vao, 1, 0);
}

void GpuMesh::draw() const {
    glBindVertexArray(mVertexArray.id());
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(mIndexCount), GL_UNSIGNED_INT, nullptr);
    glBindVertexArray(0);
}

} // namespace marion
