#pragma once
// The GPU copy of a FibreSet in one context (paper §5.2): one entry per
// centre-line vertex in four immutable buffers (centre, radius, fibre id,
// arc length) and a vertex array that feeds them to the metaball impostors as
// per-instance attributes.

#include <marion/core/GlObject.h>
#include <marion/core/ResourceManager.h>
#include <marion/data/FibreSet.h>

#include <cstddef>

namespace marion {

class MARION_EXPORT GpuFibres final : public GpuResource {
public:
    // Uploads `fibres` into the current context, block by block from its
    // paged arrays. An empty set makes no buffers. Throws GlError when the
    // driver cannot map the storage.
    explicit GpuFibres(const FibreSet& fibres);

    // Draws one 4-vertex triangle strip instance per vertex, with the vertex
    // array bound: attribute 0 is the centre (vec3, µm), 1 the radius (float;
    // enabled only when hasRadii()), 2 the fibre id + 1 (uint; 0 means empty),
    // 3 the arc length (float, µm along the polyline from its first point).
    // Does nothing for an empty set.
    void drawImpostors() const;

    [[nodiscard]] std::size_t vertexCount() const noexcept { return mVertexCount; }
    // Whether the radius buffer exists; without it the style's radius applies.
    [[nodiscard]] bool hasRadii() const noexcept { return mHasRadii; }
    // The buffers, empty for an empty set (the radius one also without radii).
    [[nodiscard]] const gl::Buffer& centres() const noexcept { return mCentres; }
    [[nodiscard]] const gl::Buffer& radii() const noexcept { return mRadii; }
    [[nodiscard]] const gl::Buffer& fibreIds() const noexcept { return mFibreIds; }
    [[nodiscard]] const gl::Buffer& arcLengths() const noexcept { return mArcLengths; }

private:
    gl::Buffer mCentres{gl::NoCreate};
    gl::Buffer mRadii{gl::NoCreate};
    gl::Buffer mFibreIds{gl::NoCreate};
    gl::Buffer mArcLengths{gl::NoCreate};
    gl::VertexArray mVertexArray{gl::NoCreate};
    std::size_t mVertexCount = 0;
    bool mHasRadii = false;
};

} // namespace marion
