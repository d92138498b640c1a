#pragma once
// The render scene of a cell (paper §3.3-3.4, §5.2-5.3): every frame is
// built as a frame graph from the request's parameters — a layer renderer per
// visible layer, the order-independent compositor, the screen-space effects
// that are on, the present pass — and only what the frame needs runs.

#include <marion/data/CellData.h>
#include <marion/gl/FrameGraph.h>
#include <marion/gl/GlFrameGraphBackend.h>
#include <marion/gl/RenderTarget.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/Camera.h>
#include <marion/scene/Parameters.h>
#include <marion/scene/Scene.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace marion {

// The parameters of a cell's layers and effects (docs/rendering.md lists
// them): per surface layer visible, opacity, colour, fresnel, contour_width,
// contour_colour, tone, halo_width, halo_colour; per fibre layer visible,
// opacity, colour, sphere_radius_um, blur_radius, lod_px; per volume layer visible,
// opacity, colour, window, level, step_um, surface_threshold; and effects.*.
[[nodiscard]] std::shared_ptr<const ParameterSchema> makeCellSchema(const CellData& cell);

using CellFrameRequest = SceneFrameRequest;

class CellScene final : public SceneRenderer {
public:
    // At most this many layers can be visible in one frame.
    static constexpr std::size_t MAX_VISIBLE_LAYERS = 8;

    // A scene over `cell` in the context current on this thread.
    CellScene(ResourceManager& resources, std::shared_ptr<const CellData> cell);

    [[nodiscard]] std::shared_ptr<const ParameterSchema> schema() const override { return mSchema; }
    [[nodiscard]] const CellData& cell() const noexcept { return *mCell; }

    // Renders one frame into the render target "cell/output" (RGBA8, sRGB
    // values) and returns it. Throws ConfigError, before any GL call, for a
    // size outside 1..8192, an invalid camera, a depth range that is not
    // 0 < near < far (finite), parameters of another schema,
    // or more than MAX_VISIBLE_LAYERS visible layers.
    const RenderTarget& render(const CellFrameRequest& request, const ParameterSet& parameters,
                               FrameReport* report = nullptr) override;

    // A camera that frames the cell's bounds from the front and above, with
    // vertical field of view `fovDeg`, for an image of `aspect`.
    [[nodiscard]] Camera framingCamera(float fovDeg, float aspect) const override;
    [[nodiscard]] Camera framingCamera() const { return framingCamera(40.0f, 16.0f / 9.0f); }

private:
    ResourceManager& mResources;
    std::shared_ptr<const CellData> mCell;
    std::shared_ptr<const ParameterSchema> mSchema;
    GlFrameGraphBackend mBackend;
};

// The render scene of the cell plugin (scenes/cell-render): the schema of
// makeCellSchema and a CellScene per worker.
class CellRenderScene : public RenderScene {
public:
    [[nodiscard]] std::shared_ptr<const ParameterSchema>
    schema(const CellData& cell) const override;
    // None; the variant build the reload tests use plays 12 s from 0.
    [[nodiscard]] std::optional<SceneTimeline> timeline() const override;
    [[nodiscard]] std::unique_ptr<SceneRenderer>
    createRenderer(ResourceManager& resources, std::shared_ptr<const CellData> cell) const override;
};

} // namespace marion
