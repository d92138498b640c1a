#include <marion/scene/Scene.h>

#include <nlohmann/json.hpp>

namespace marion {

// The interfaces' key functions: their vtables and type information live in
// this library, shared by every plugin.
SceneRenderer::~SceneRenderer() = default;
RenderScene::~RenderScene() = default;
DataScene::~DataScene() = default;

std::string FrameReport::toJson() const {
    nlohmann::json list = nlohmann::json::array();
    for (const Pass& pass : passes) {
        list.push_back(
            {{"name", pass.name},
             {"layer", pass.layer.empty() ? nlohmann::json(nullptr) : nlohmann::json(pass.layer)},
             {"effect",
              pass.effect.empty() ? nlohmann::json(nullptr) : nlohmann::json(pass.effect)},
             // A timer the driver could not read is null, never a guess.
             {"gpu_ms", pass.gpuMs >= 0.0 ? nlohmann::json(pass.gpuMs) : nlohmann::json(nullptr)}});
    }
    nlohmann::json area(nullptr);
    if (renderArea) {
        area = {renderArea->x, renderArea->y, renderArea->width, renderArea->height};
    }
    return nlohmann::json({{"passes", list}, {"total_ms", totalGpuMs}, {"render_area", area}})
        .dump(2);
}

} // namespace marion
