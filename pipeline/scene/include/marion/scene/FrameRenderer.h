#pragma once
// A frame as a host asks for it (marion-server's renders, marion-render):
// a size, a camera or the one framing the data at the frame's aspect, the
// parameters, and a quality preset. A preset renders the frame smaller
// (QualitySettings::resolutionScale) and scales it up on the GPU, so the
// host always gets the size it asked for, and names the JPEG quality to
// encode it with. Both hosts render through this one type, so marion-render
// --preset writes what the server sends for that preset.

#include <marion/core/Export.h>
#include <marion/gl/RenderTarget.h>
#include <marion/render/Camera.h>
#include <marion/scene/Parameters.h>
#include <marion/scene/QualityPreset.h>

#include <map>
#include <memory>
#include <optional>

namespace marion {

struct CellData;
struct FrameReport;
class SceneRenderer;

struct HostFrameRequest {
    Extent size{640, 360};
    std::optional<Camera> camera;        // default: FrameRenderer::framingCamera(size)
    std::optional<QualityPreset> preset; // default: full size, the parameters as given
    bool depth = false;                  // the frame's depth too (RenderedFrame::depth)
};

struct RenderedFrame {
    const RenderTarget* target = nullptr; // exactly the requested size; valid until the next render
    Extent renderedSize;                  // what the scene rendered before scaling up
    std::optional<int> jpegQuality;       // the preset's; empty without one
    // With HostFrameRequest::depth: the composite's linear depth (R32F, µm
    // along the view axis, EMPTY_DEPTH where empty) at renderedSize, which a
    // preset may make smaller than the colour; valid until the next render.
    const gl::Texture* depth = nullptr;
};

// Lives on the GL thread of the SceneRenderer it renders with; keeps a
// framing camera per aspect and the target a preset's frame is scaled into.
class MARION_EXPORT FrameRenderer {
public:
    // The framing cameras' vertical field of view unless a host asks for
    // another (the protocol's default fov_deg).
    static constexpr float FRAMING_FOV_DEG = 40.0f;

    // Renders with `renderer`, whose data `cell` are (the presets scale the
    // sizes of its layers); both must outlive this.
    FrameRenderer(SceneRenderer& renderer, const CellData& cell,
                  float framingFovDeg = FRAMING_FOV_DEG);
    ~FrameRenderer();
    FrameRenderer(const FrameRenderer&) = delete;
    FrameRenderer& operator=(const FrameRenderer&) = delete;

    // Renders `parameters` as `request` asks, with the preset's settings
    // applied (applyQuality). Throws ConfigError for a request or parameters
    // the scene refuses, and what the scene's render() throws.
    RenderedFrame render(const HostFrameRequest& request, ParameterSet parameters,
                         FrameReport* report = nullptr);

    // The camera framing the data for a frame of `size`, computed once per
    // aspect (to 1/1000) and then reused.
    [[nodiscard]] const Camera& framingCamera(Extent size);

    // The size a frame of `size` is rendered at under `settings`: each side
    // scaled and rounded, at least 1.
    [[nodiscard]] static Extent renderedSize(Extent size, const QualitySettings& settings) noexcept;

private:
    SceneRenderer& mRenderer;
    const CellData& mCell;
    float mFramingFovDeg;
    std::map<int, Camera> mFraming; // by aspect x 1000
    std::unique_ptr<RenderTarget> mScaled;
};

} // namespace marion
