#include <marion/gl/OpenGL.h>
#include <marion/scene/FrameRenderer.h>
#include <marion/scene/Scene.h>

#include <algorithm>
#include <cmath>

namespace marion {
namespace {

// Framing cameras kept before the cache starts over (clients that resize
// their window step through many aspects).
constexpr std::size_t MAX_FRAMING_CAMERAS = 64;

} // namespace

FrameRenderer::FrameRenderer(SceneRenderer& renderer, const CellData& cell, float framingFovDeg)
    : mRenderer(renderer)
    , mCell(cell)
    , mFramingFovDeg(framingFovDeg) {}

FrameRenderer::~FrameRenderer() = default;

Extent FrameRenderer::renderedSize(Extent size, const QualitySettings& settings) noexcept {
    const auto scaled = [&](int side) {
        return std::max(
            1, static_cast<int>(std::lround(static_cast<float>(side) * settings.resolutionScale)));
    };
    return {scaled(size.width), scaled(size.height)};
}

const Camera& FrameRenderer::framingCamera(Extent size) {
    const float aspect =
        static_cast<float>(size.width) / static_cast<float>(std::max(size.height, 1));
    const int key = static_cast<int>(std::lround(aspect * 1000.0f));
    auto it = mFraming.find(key);
    if (it == mFraming.end()) {
        if (mFraming.size() > MAX_FRAMING_CAMERAS) {
            mFraming.clear();
        }
        it = mFraming.emplace(key, mRenderer.framingCamera(mFramingFovDeg, aspect)).first;
    }
    return it->second;
}

RenderedFrame FrameRenderer::render(const HostFrameRequest& request, ParameterSet parameters,
                                    FrameReport* report) {
    RenderedFrame frame;
    frame.renderedSize = request.size;
    if (request.preset) {
        const QualitySettings settings = qualitySettings(*request.preset);
        applyQuality(settings, mCell, parameters);
        frame.renderedSize = renderedSize(request.size, settings);
        frame.jpegQuality = settings.jpegQuality;
    }
    // The framing camera is the requested frame's, not the reduced one's:
    // rounding may shift the aspect by a pixel's worth.
    const Camera camera = request.camera ? *request.camera : framingCamera(request.size);
    frame.target = &mRenderer.render({frame.renderedSize, camera, std::nullopt, request.depth},
                                     parameters, report);
    if (request.depth) {
        frame.depth = &frame.target->colour(1);
    }
    if (frame.renderedSize == request.size) {
        return frame;
    }
    if (!mScaled || mScaled->size() != request.size) {
        mScaled.reset(); // its memory before the next one's
        mScaled = std::make_unique<RenderTarget>(
            RenderTargetDesc{{TextureFormat::RGBA8}, std::nullopt, 1.0f}, request.size,
            "frame/scaled");
    }
    glBlitNamedFramebuffer(frame.target->framebuffer().id(), mScaled->framebuffer().id(), 0, 0,
                           frame.renderedSize.width, frame.renderedSize.height, 0, 0,
                           request.size.width, request.size.height, GL_COLOR_BUFFER_BIT, GL_LINEAR);
    frame.target = mScaled.get();
    return frame;
}

} // namespace marion
