#include <marion/core/Error.h>
#include <marion/core/OpenGL.h>
#include <marion/render/GpuMesh.h>

#include <cstddef>
#include <vector>

namespace marion {

GpuMesh::GpuMesh(const Mesh& mesh)
    : mIndexCount(mesh.indices.size())
    , mBounds(mesh.bounds()) {
    mesh.validate();
    if (mesh.normals.empty()) {
        throw DataError("mesh has no normals; compute them before uploading");
    }
    if (mesh.indices.empty()) {
        throw DataError("mesh has no triangles");
    }
    struct Vertex {
        glm::vec3 position;
        glm::vec3 normal;
    };
    std::vector<Vertex> vertices(mesh.positions.size());
    for (std::size_t i = 0; i < vertices.size(); ++i) {
        vertices[i] = {mesh.positions[i], mesh.normals[i]};
    }
    mVertices = gl::Buffer{};
    glNamedBufferStorage(mVertices.id(), static_cast<GLsizeiptr>(vertices.size() * sizeof(Vertex)),
                         vertices.data(), 0);
    mIndices = gl::Buffer{};
    glNamedBufferStorage(mIndices.id(),
                         static_cast<GLsizeiptr>(mesh.indices.size() * sizeof(std::uint32_t)),
                         mesh.indices.data(), 0);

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
