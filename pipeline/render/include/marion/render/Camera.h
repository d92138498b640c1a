#pragma once
// A perspective camera as the protocol sends it: eye, target, up and a
// vertical field of view.

#include <marion/core/Export.h>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

namespace marion {

struct Camera {
    glm::vec3 eye{0.0f, 0.0f, 3.0f};
    glm::vec3 target{0.0f};
    glm::vec3 up{0.0f, 1.0f, 0.0f};
    float fovDeg = 40.0f;

    // World to eye space.
    [[nodiscard]] MARION_EXPORT glm::mat4 view() const;
    // Eye to clip space for `aspect` (width / height), depth range
    // [nearPlane, farPlane] mapped to GL's [-1, 1].
    [[nodiscard]] MARION_EXPORT glm::mat4 projection(float aspect, float nearPlane,
                                                     float farPlane) const;
    // Throws ConfigError when eye and target coincide, up is parallel to the
    // view direction or zero, fov is outside (1, 179) degrees, or a
    // coordinate is not finite.
    MARION_EXPORT void validate() const;
};

// Near and far planes that hold a bounding sphere (centre, radius) seen from
// `camera`, with the near plane kept at a sane fraction of the far one so
// depth precision does not collapse when the eye is inside the sphere.
struct DepthRange {
    float nearPlane;
    float farPlane;
};
[[nodiscard]] MARION_EXPORT DepthRange fitDepthRange(const Camera& camera, const glm::vec3& centre,
                                                     float radius) noexcept;

// The view and projection of one frame, shared by every pass that draws into
// it: one depth range for the whole scene, so depths of different layers
// compare.
struct FrameView {
    glm::mat4 view{1.0f};
    glm::mat4 projection{1.0f};
    DepthRange depth{0.1f, 10.0f};
    glm::vec3 eye{0.0f};    // camera position, world (µm)
    bool reversedZ = false; // projection maps near to depth 1 and far to 0 (clip z in [0, 1])
};

// The frame view of `camera` at `aspect` (width / height) with the depth
// range fitted to the scene's bounding sphere (centre, radius).
[[nodiscard]] MARION_EXPORT FrameView makeFrameView(const Camera& camera, float aspect,
                                                    const glm::vec3& centre, float radius);

// The same with a reversed-Z projection for glClipControl(GL_LOWER_LEFT,
// GL_ZERO_TO_ONE) and a floating-point depth buffer cleared to 0 and tested
// with GL_GREATER: depth precision is then nearly uniform in log depth, so a
// near plane of 1e-4 and a far one of 1e6 still resolve (Reed 2015).
[[nodiscard]] MARION_EXPORT FrameView makeReversedZFrameView(const Camera& camera, float aspect,
                                                             const glm::vec3& centre, float radius);

// The same with an explicit depth range.
[[nodiscard]] MARION_EXPORT FrameView makeReversedZFrameView(const Camera& camera, float aspect,
                                                             DepthRange range);

// A reversed-Z, zero-to-one perspective projection (see makeReversedZFrameView).
[[nodiscard]] MARION_EXPORT glm::mat4 reversedZPerspective(float fovYRadians, float aspect,
                                                           float nearPlane, float farPlane);

} // namespace marion
