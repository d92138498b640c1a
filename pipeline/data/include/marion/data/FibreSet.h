#pragma once
// Centre-lines of tubular organelles (mitochondria, microtubules): polylines,
// each with an id and optionally a radius per vertex. All points of a set live
// in one paged array; a fibre is a range of it.

#include <marion/core/Export.h>
#include <marion/data/Mesh.h>
#include <marion/data/PagedArray.h>

#include <glm/vec3.hpp>

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace marion {

struct FibreRange {
    std::uint32_t id = 0;    // stable identity (a fibre-id buffer separates fibres by it)
    std::uint32_t first = 0; // index of its first point in points()
    std::uint32_t count = 0; // number of points
};

class MARION_EXPORT FibreSet {
public:
    // Appends a fibre. `radii` must be empty when the set has no radii and
    // one per point when it has them (the first fibre decides). Throws
    // DataError for a mismatch, a non-finite coordinate or radius, a negative
    // radius, or more than 2^32 points in the set.
    void addFibre(std::uint32_t id, std::span<const glm::vec3> points,
                  std::span<const float> radii = {});

    [[nodiscard]] std::size_t fibreCount() const noexcept { return mFibres.size(); }
    [[nodiscard]] std::size_t vertexCount() const noexcept { return mPoints.size(); }
    [[nodiscard]] bool hasRadii() const noexcept { return mHasRadii; }
    [[nodiscard]] const std::vector<FibreRange>& fibres() const noexcept { return mFibres; }
    [[nodiscard]] const PagedArray<glm::vec3>& points() const noexcept { return mPoints; }
    [[nodiscard]] const PagedArray<float>& radii() const noexcept { return mRadii; }
    // Points of fibre `f`, copied out (fibres are short; the set is paged).
    [[nodiscard]] std::vector<glm::vec3> fibrePoints(std::size_t f) const;
    // Radii of fibre `f`, or empty when the set has none.
    [[nodiscard]] std::vector<float> fibreRadii(std::size_t f) const;

    // Sum of the lengths of all fibres, in the points' unit.
    [[nodiscard]] double totalLength() const noexcept;
    // Length of fibre `f`.
    [[nodiscard]] double length(std::size_t f) const noexcept;
    [[nodiscard]] Bounds bounds() const noexcept;

private:
    std::vector<FibreRange> mFibres;
    PagedArray<glm::vec3> mPoints;
    PagedArray<float> mRadii;
    bool mHasRadii = false;
};

} // namespace marion
