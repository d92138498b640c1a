#pragma once
// The GPU copy of a FibreSet in one context (paper §5.2): one entry per
// centre-line vertex in five immutable buffers (centre, radius, fibre id,
// arc length, level-of-detail spacing) and a vertex array that feeds them to
// the metaball impostors as per-instance attributes.
//
// Level of detail: the vertices of a fibre form a binary hierarchy by their
// index i within it (level t = the number of trailing zero bits of i, so
// every 2^L-th vertex is at level L or above); both ends are always drawn.
// A vertex's lodSpacing is the spacing of the sparsest set without it,
// 2^(t + 1) x the fibre's longest segment. An impostor whose lodSpacing is
// at most the spacing a frame allows there is skipped; then any two drawn
// neighbours lie at most that allowed spacing (at some skipped vertex
// between them) apart along the fibre.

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
    // 3 the arc length (float, µm along the polyline from its first point),
    // 4 the level-of-detail spacing (float, µm; FLT_MAX at a fibre's ends).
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
    [[nodiscard]] const gl::Buffer& lodSpacings() const noexcept { return mLodSpacings; }

private:
    gl::Buffer mCentres{gl::NoCreate};
    gl::Buffer mRadii{gl::NoCreate};
    gl::Buffer mFibreIds{gl::NoCreate};
    gl::Buffer mArcLengths{gl::NoCreate};
    gl::Buffer mLodSpacings{gl::NoCreate};
    gl::VertexArray mVertexArray{gl::NoCreate};
    std::size_t mVertexCount = 0;
    bool mHasRadii = false;
};

} // namespace marion
