#pragma once
// The metaball impostors of a FibreSet are drawn a run of spheres per quad
// (paper §5.2 draws a quad per sphere): one camera-facing quad bounds the
// few spheres of a stretch of one fibre, and its fragments ray-cast all of
// them. A framed cell has tens of thousands of visible spheres a few pixels
// wide; per-sphere quads spend most of their time in vertex processing and
// triangle set-up, and overlap each other several times.
//
// Level of detail: the runs of a fibre form a binary tree. A run at level L
// covers the vertices of an aligned index range of SPHERES_PER_RUN x 2^L
// vertices, of which it draws every 2^L-th (the range's first one first)
// and, where the range holds the fibre's last vertex off that stride, that
// one too; its parent at level L + 1 covers its range and its sibling's.
// Drawing a run at level L leaves out the vertices between its spheres, so
// two drawn neighbours along the fibre lie at most 2^L x the fibre's longest
// segment apart. A frame allows some level at each run from the run's
// bounding sphere (the allowed spacing is that of docs/rendering.md, "Fibre
// level of detail"), and the impostor shader draws a run when its level is
// allowed there and its parent's is not: going down from a fibre's top run
// to any vertex, the first run whose level is allowed is drawn. Level 0 is
// always allowed, so every vertex lies in a drawn run; a run's bound holds
// its children's, so the allowed level only grows going down and one run is
// drawn on the way (rounding could make it two, which draws some spheres
// twice, never none).

#include <marion/core/Export.h>
#include <marion/data/FibreSet.h>

#include <glm/vec4.hpp>

#include <cstdint>
#include <vector>

namespace marion {

// Spheres on a run's stride; a run draws one more where it ends its fibre.
constexpr std::uint32_t SPHERES_PER_RUN = 8;
// A run's parent at the top of its fibre's tree.
constexpr std::uint32_t NO_RUN = UINT32_MAX;

// One run, laid out as std430 for shaders/fibres/impostor.vert.
struct SphereRun {
    glm::vec4 bound; // centre (µm, world) and radius of a sphere holding the range's centres
    std::uint32_t first = 0; // index of the first vertex in the set's points
    std::uint32_t count = 0; // vertices on the stride: first + i x 2^level, i < count
    std::uint32_t endOffset =
        0; // the fibre's last vertex is first + endOffset; 0: none off the stride
    std::uint32_t parent = NO_RUN; // index of the run one level up
    std::uint32_t fibre = 0; // fibre id + 1 (0 marks an empty pixel; the largest id saturates)
    std::uint32_t level = 0;
    float minRadius = 0.0f;      // µm, the smallest radius in the range; 0 for a set without radii
    float longestSegment = 0.0f; // µm, the fibre's longest segment
};
static_assert(sizeof(SphereRun) == 48, "std430 layout of struct SphereRun in impostor.vert");

// The runs of every fibre of `fibres`, fibre by fibre and within a fibre
// level by level from 0, so that a run's parent comes after it.
[[nodiscard]] MARION_EXPORT std::vector<SphereRun> buildSphereRuns(const FibreSet& fibres);

} // namespace marion
