#pragma once
// The camera moves the rendering studies measure: an orbit about the up
// axis through the target (a finger dragging) and a dolly (a pinch).

#include <marion/render/Camera.h>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

#include <cmath>

namespace marion::bench {

// `camera` orbited by `degrees` about its up axis through the target.
[[nodiscard]] inline Camera orbit(Camera camera, float degrees) {
    const glm::vec3 axis = glm::normalize(camera.up);
    const glm::vec3 offset = camera.eye - camera.target;
    const float a = glm::radians(degrees);
    // Rodrigues' rotation of the offset about the axis.
    const glm::vec3 rotated = offset * std::cos(a) + glm::cross(axis, offset) * std::sin(a) +
                              axis * glm::dot(axis, offset) * (1.0f - std::cos(a));
    camera.eye = camera.target + rotated;
    return camera;
}

// `camera` at `factor` times its distance to the target.
[[nodiscard]] inline Camera dolly(Camera camera, float factor) {
    camera.eye = camera.target + (camera.eye - camera.target) * factor;
    return camera;
}

} // namespace marion::bench
