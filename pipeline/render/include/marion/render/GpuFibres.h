#pragma once
// The GPU copy of a FibreSet in one context (paper §5.2), for the metaball
// impostors: three immutable shader-storage buffers, the spheres (one vec4
// per centre-line vertex: centre in µm, radius), the arc length of each
// vertex along its polyline, and the runs of spheres that the impostors are
// drawn by (SphereRuns.h: a quad per run, the runs a binary tree per fibre
// for the level of detail).

#include <marion/data/FibreSet.h>
#include <marion/gl/GlObject.h>
#include <marion/gl/ResourceManager.h>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace marion {

class MARION_EXPORT GpuFibres final : public GpuResource {
public:
    // Shader-storage binding points of the buffers while drawImpostors() draws.
    static constexpr std::uint32_t SPHERES_BINDING = 0;
    static constexpr std::uint32_t ARC_LENGTHS_BINDING = 1;
    static constexpr std::uint32_t RUNS_BINDING = 2;

    // Uploads `fibres` into the current context, block by block from its
    // paged arrays, and builds its runs. An empty set makes no buffers.
    // Throws GlError when the driver cannot map the storage.
    explicit GpuFibres(const FibreSet& fibres);

    // Draws one 4-vertex triangle strip instance per run with the current
    // program, the three buffers bound to their binding points and an empty
    // vertex array: instance i is run firstRun + i, where firstRun is set
    // per draw call (GLSL uint) at uniform `firstRunLocation` of the current
    // program. Does nothing for an empty set.
    void drawImpostors(int firstRunLocation) const;

    [[nodiscard]] std::size_t vertexCount() const noexcept { return mVertexCount; }
    [[nodiscard]] std::size_t runCount() const noexcept { return mRunCount; }
    // Whether the spheres carry radii; without them the style's radius
    // applies and the buffer holds 0.
    [[nodiscard]] bool hasRadii() const noexcept { return mHasRadii; }
    // Boxes that hold the sphere centres tightly (clusterBounds(); none for
    // an empty set) and the largest radius the spheres carry (0 without
    // radii), for the layer's footprint on screen.
    [[nodiscard]] const std::vector<Bounds>& centreBounds() const noexcept { return mCentreBounds; }
    [[nodiscard]] float maxRadius() const noexcept { return mMaxRadius; }
    // The buffers, empty for an empty set.
    [[nodiscard]] const gl::Buffer& spheres() const noexcept { return mSpheres; }
    [[nodiscard]] const gl::Buffer& arcLengths() const noexcept { return mArcLengths; }
    [[nodiscard]] const gl::Buffer& runs() const noexcept { return mRuns; }

private:
    gl::Buffer mSpheres{gl::NoCreate};
    gl::Buffer mArcLengths{gl::NoCreate};
    gl::Buffer mRuns{gl::NoCreate};
    gl::VertexArray mVertexArray{gl::NoCreate};
    std::size_t mVertexCount = 0;
    std::size_t mRunCount = 0;
    std::vector<Bounds> mCentreBounds;
    float mMaxRadius = 0.0f;
    bool mHasRadii = false;
};

} // namespace marion
