#include <marion/core/Error.h>
#include <marion/data/FibreSet.h>

#include <glm/geometric.hpp>

#include <cmath>
#include <limits>
#include <string>

namespace marion {

void FibreSet::addFibre(std::uint32_t id, std::span<const glm::vec3> points,
                        std::span<const float> radii) {
    const std::string which = "fibre " + std::to_string(id);
    if (mFibres.empty() && mPoints.empty()) {
        mHasRadii = !radii.empty();
    }
    if (mHasRadii && radii.size() != points.size()) {
        throw DataError(which + " has " + std::to_string(radii.size()) + " radii for " +
                        std::to_string(points.size()) + " points");
    }
    if (!mHasRadii && !radii.empty()) {
        throw DataError(which + " has radii but the fibres before it have none");
    }
    if (mPoints.size() + points.size() > std::numeric_limits<std::uint32_t>::max()) {
        throw DataError(which + ": a fibre set holds at most 2^32 points");
    }
    for (std::size_t i = 0; i < points.size(); ++i) {
        const glm::vec3& p = points[i];
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
            throw DataError(which + " point " + std::to_string(i) + " is not finite");
        }
    }
    for (std::size_t i = 0; i < radii.size(); ++i) {
        if (!std::isfinite(radii[i]) || radii[i] < 0.0f) {
            throw DataError(which + " radius " + std::to_string(i) + " is negative or not finite");
        }
    }
    mFibres.push_back({id, static_cast<std::uint32_t>(mPoints.size()),
                       static_cast<std::uint32_t>(points.size())});
    mPoints.append(points);
    mRadii.append(radii);
}

std::vector<glm::vec3> FibreSet::fibrePoints(std::size_t f) const {
    const FibreRange& range = mFibres.at(f);
    std::vector<glm::vec3> out(range.count);
    mPoints.copyTo(range.first, out);
    return out;
}

std::vector<float> FibreSet::fibreRadii(std::size_t f) const {
    if (!mHasRadii) {
        return {};
    }
    const FibreRange& range = mFibres.at(f);
    std::vector<float> out(range.count);
    mRadii.copyTo(range.first, out);
    return out;
}

double FibreSet::length(std::size_t f) const noexcept {
    const FibreRange& range = mFibres[f];
    double total = 0.0;
    for (std::uint32_t i = 1; i < range.count; ++i) {
        total += glm::length(glm::dvec3(mPoints[range.first + i]) -
                             glm::dvec3(mPoints[range.first + i - 1]));
    }
    return total;
}

double FibreSet::totalLength() const noexcept {
    double total = 0.0;
    for (std::size_t f = 0; f < mFibres.size(); ++f) {
        total += length(f);
    }
    return total;
}

Bounds FibreSet::bounds() const noexcept {
    return boundsOf(mPoints);
}

} // namespace marion
