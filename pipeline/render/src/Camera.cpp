#include <marion/core/Error.h>
#include <marion/render/Camera.h>

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>

namespace marion {

glm::mat4 Camera::view() const {
    return glm::lookAt(eye, target, up);
}

glm::mat4 Camera::projection(float aspect, float nearPlane, float farPlane) const {
    return glm::perspective(glm::radians(fovDeg), aspect, nearPlane, farPlane);
}

void Camera::validate() const {
    const auto finite = [](const glm::vec3& v) {
        return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
    };
    if (!finite(eye) || !finite(target) || !finite(up) || !std::isfinite(fovDeg)) {
        throw ConfigError("camera has a coordinate that is not a finite number");
    }
    const glm::vec3 direction = target - eye;
    const float distance = glm::length(direction);
    if (distance < 1e-6f) {
        throw ConfigError("camera eye and target coincide; the view direction is undefined");
    }
    const float upLength = glm::length(up);
    if (upLength < 1e-6f) {
        throw ConfigError("camera up vector is zero");
    }
    // sin of the angle between up and the view direction.
    if (glm::length(glm::cross(direction / distance, up / upLength)) < 1e-4f) {
        throw ConfigError("camera up vector is parallel to the view direction");
    }
    if (!(fovDeg > 1.0f && fovDeg < 179.0f)) {
        throw ConfigError("camera field of view must be between 1 and 179 degrees, not " +
                          std::to_string(fovDeg));
    }
}

DepthRange fitDepthRange(const Camera& camera, const glm::vec3& centre, float radius) noexcept {
    // 1:10^4 keeps 24-bit depth precise enough for contour detection across
    // the scene while still admitting an eye inside the bounding sphere.
    constexpr float MIN_NEAR_FRACTION = 1e-4f;
    const glm::vec3 direction = glm::normalize(camera.target - camera.eye);
    const float along = glm::dot(centre - camera.eye, direction);
    const float farPlane = std::max(along + radius, radius) * 1.01f;
    const float nearPlane = std::max(along - radius, farPlane * MIN_NEAR_FRACTION);
    return {nearPlane, farPlane};
}

FrameView makeFrameView(const Camera& camera, float aspect, const glm::vec3& centre, float radius) {
    FrameView frame;
    frame.depth = fitDepthRange(camera, centre, radius);
    frame.view = camera.view();
    frame.projection = camera.projection(aspect, frame.depth.nearPlane, frame.depth.farPlane);
    frame.eye = camera.eye;
    return frame;
}

glm::mat4 reversedZPerspective(float fovYRadians, float aspect, float nearPlane, float farPlane) {
    const float f = 1.0f / std::tan(fovYRadians * 0.5f);
    glm::mat4 m(0.0f);
    m[0][0] = f / aspect;
    m[1][1] = f;
    // z_ndc = (n f / (f - n) - z_eye n / (f - n) ... ) / -z_eye: 1 at the near
    // plane, 0 at the far one.
    m[2][2] = nearPlane / (farPlane - nearPlane);
    m[2][3] = -1.0f;
    m[3][2] = farPlane * nearPlane / (farPlane - nearPlane);
    return m;
}

FrameView makeReversedZFrameView(const Camera& camera, float aspect, const glm::vec3& centre,
                                 float radius) {
    return makeReversedZFrameView(camera, aspect, fitDepthRange(camera, centre, radius));
}

FrameView makeReversedZFrameView(const Camera& camera, float aspect, DepthRange range) {
    FrameView frame;
    frame.depth = range;
    frame.view = camera.view();
    frame.projection = reversedZPerspective(glm::radians(camera.fovDeg), aspect,
                                            frame.depth.nearPlane, frame.depth.farPlane);
    frame.eye = camera.eye;
    frame.reversedZ = true;
    return frame;
}

} // namespace marion
