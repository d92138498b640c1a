#pragma once
// The GPU copy of a Mesh in one context: interleaved position + normal
// vertices, 32-bit indices and a vertex array that binds them.

#include <marion/data/Mesh.h>
#include <marion/gl/GlObject.h>
#include <marion/gl/ResourceManager.h>
#include <marion/processing/MeshMeasures.h>

#include <cstddef>
#include <vector>

namespace marion {

class MARION_EXPORT GpuMesh final : public GpuResource {
public:
    // Uploads `mesh` (validated first; normals required) into immutable
    // buffers in the current context. Throws DataError for a broken mesh.
    explicit GpuMesh(const Mesh& mesh);

    // Which way its closed pieces face (closedWinding(), once at upload).
    [[nodiscard]] MeshWinding winding() const noexcept { return mWinding; }

    // Draws every triangle with the vertex array bound; attribute 0 is the
    // position, 1 the normal.
    void draw() const;

    [[nodiscard]] std::size_t indexCount() const noexcept { return mIndexCount; }
    [[nodiscard]] const Bounds& bounds() const noexcept { return mBounds; }
    // Boxes that hold the positions tightly (clusterBounds(), at upload),
    // for the layer's footprint on screen.
    [[nodiscard]] const std::vector<Bounds>& clusterBounds() const noexcept {
        return mClusterBounds;
    }

private:
    gl::Buffer mVertices{gl::NoCreate};
    gl::Buffer mIndices{gl::NoCreate};
    gl::VertexArray mVertexArray{gl::NoCreate};
    std::size_t mIndexCount = 0;
    Bounds mBounds;
    std::vector<Bounds> mClusterBounds;
    MeshWinding mWinding = MeshWinding::Unknown;
};

} // namespace marion
