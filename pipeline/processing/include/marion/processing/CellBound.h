#pragma once
// Keeping a layer inside its cell (the manifest's "cell" and "within"):
// the bound is a closed surface, filled into a grid of inside voxels and
// dilated by a margin; fibres are cut where they leave it, volumes are
// masked and cropped to it, surfaces keep the pieces that lie mostly in it.

#include <marion/core/Export.h>
#include <marion/data/FibreSet.h>
#include <marion/data/Mesh.h>
#include <marion/data/Volume.h>

#include <glm/vec3.hpp>

#include <cstddef>
#include <memory>
#include <optional>
#include <string>

namespace marion {

// What clipping to a bound kept, for the log and the tests.
struct ClipReport {
    double keptFraction = 1.0; // of length (fibres), voxels (volumes) or vertices (surfaces)
    std::size_t piecesKept = 0;
    std::size_t piecesDropped = 0;
    std::size_t piecesStraddling = 0; // surfaces: pieces partly inside and partly out
};

class MARION_EXPORT CellBound {
public:
    // The solid that `surface` encloses, grown by `marginUm`, filled on a
    // grid of cubic voxels fine enough for the margin (at most
    // `maxVoxels`). Inside is decided per grid column by the signed
    // crossings of the surface (non-zero winding), so a closed surface of
    // either winding works; a surface with holes is filled where its
    // crossings pair up, and `boundaryEdges()` says it was open. Throws
    // DataError for an empty surface or a margin that is not finite and >= 0.
    // A fibre may stray out of the solid into the margin for at most
    // `maxExcursionUm` of its length at a time (see clip); by default twice
    // the margin, which forgives an end that pokes out and a crossing
    // steeper than 30 degrees.
    CellBound(const Mesh& surface, float marginUm,
              std::optional<float> maxExcursionUm = std::nullopt,
              std::size_t maxVoxels = std::size_t{1} << 25);

    // Whether `p` (µm) lies in the bound, margin included.
    [[nodiscard]] bool contains(glm::vec3 p) const noexcept;
    [[nodiscard]] float gridSpacingUm() const noexcept { return mSpacing; }
    [[nodiscard]] std::size_t boundaryEdges() const noexcept { return mBoundaryEdges; }

    // The parts of every fibre inside the bound, each cut where it leaves (the
    // crossing found to a hundredth of the grid spacing), keeping the
    // fibre's id. The margin forgives a fibre of the cell that strays out
    // briefly, not one that runs along the outside: a run in the margin
    // longer than the excursion limit is cut where it leaves the solid, and
    // a piece is kept only when it enters the solid itself. Pieces of one
    // point are dropped.
    [[nodiscard]] FibreSet clip(const FibreSet& fibres, ClipReport* report = nullptr) const;
    // The volume with every voxel outside the bound set to 0, cropped to the
    // voxels the bound covers (origin moved to match). An empty intersection
    // gives a 1 x 1 x 1 volume of 0.
    [[nodiscard]] Volume clip(const Volume& volume, ClipReport* report = nullptr) const;
    // The edge-connected pieces of `mesh` of which at least half the
    // vertices lie inside; the others are dropped whole. The report counts
    // the pieces that lie partly outside (processCell makes a surface from a
    // volume again from the part of its mask inside the bound then).
    [[nodiscard]] Mesh clip(const Mesh& mesh, ClipReport* report = nullptr) const;

private:
    // 2 in the solid, 1 in the margin, 0 outside.
    [[nodiscard]] int depth(glm::vec3 p) const noexcept;

    float mSpacing = 0.0f;
    float mMaxExcursionUm = 0.0f;
    std::size_t mBoundaryEdges = 0;
    std::shared_ptr<const Volume> mInside; // 1 where the dilated bound is
};

} // namespace marion
