// FrameRenderer: what marion-server and marion-render render a request with.
// A scene that clears its frame to one colour shows what the frame renderer
// asked of it (sizes, parameters, cameras); the cell scene shows that a
// frame without a reduction is the scene's own.
#include "GlTest.h"
#include "PixelCompare.h"
#include "SyntheticCell.h"

#include <marion/gl/OpenGL.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scene/FrameRenderer.h>
#include <marion/scenes/CellScene.h>

#include <gtest/gtest.h>

#include <memory>
#include <optional>
#include <vector>

namespace marion {
namespace {

// Clears its frame to opaque red and records every request and the
// parameters of the last one; framing cameras are counted.
class RecordingScene final : public SceneRenderer {
public:
    explicit RecordingScene(const CellData& cell)
        : mSchema(makeCellSchema(cell)) {}

    [[nodiscard]] std::shared_ptr<const ParameterSchema> schema() const override { return mSchema; }

    const RenderTarget& render(const SceneFrameRequest& request, const ParameterSet& parameters,
                               FrameReport* /*report*/) override {
        requests.push_back(request);
        last.emplace(parameters);
        if (!mTarget || mTarget->size() != request.size) {
            mTarget.reset();
            mTarget = std::make_unique<RenderTarget>(
                RenderTargetDesc{{TextureFormat::RGBA8}, std::nullopt, 1.0f}, request.size,
                "test/recording");
        }
        const float red[4] = {1.0f, 0.0f, 0.0f, 1.0f};
        glClearNamedFramebufferfv(mTarget->framebuffer().id(), GL_COLOR, 0, red);
        return *mTarget;
    }

    [[nodiscard]] Camera framingCamera(float fovDeg, float aspect) const override {
        ++framingCameras;
        Camera camera;
        camera.eye = {0.0f, -10.0f * aspect, 1.0f};
        camera.target = {0.0f, 0.0f, 0.0f};
        camera.up = {0.0f, 0.0f, 1.0f};
        camera.fovDeg = fovDeg;
        return camera;
    }

    std::vector<SceneFrameRequest> requests;
    std::optional<ParameterSet> last;
    mutable int framingCameras = 0;

private:
    std::shared_ptr<const ParameterSchema> mSchema;
    std::unique_ptr<RenderTarget> mTarget;
};

bool sameCamera(const Camera& a, const Camera& b) {
    return a.eye == b.eye && a.target == b.target && a.up == b.up && a.fovDeg == b.fovDeg;
}

class FrameRendererGLTest : public test::GLTest {
protected:
    std::shared_ptr<const CellData> mCell = test::makeTestCell();
    RecordingScene mScene{*mCell};
    FrameRenderer mFrames{mScene, *mCell};
};

TEST_F(FrameRendererGLTest, APresetRendersSmallerAndGivesTheRequestedSize) {
    for (const Extent size : {Extent{640, 360}, Extent{101, 57}}) {
        const RenderedFrame frame =
            mFrames.render({size, std::nullopt, QualityPreset::Low}, mScene.defaults());
        // Low renders at half the size, each side rounded.
        const Extent half{static_cast<int>(std::lround(size.width * 0.5)),
                          static_cast<int>(std::lround(size.height * 0.5))};
        EXPECT_EQ(mScene.requests.back().size, half);
        EXPECT_EQ(frame.renderedSize, half);
        ASSERT_NE(frame.target, nullptr);
        EXPECT_EQ(frame.target->size(), size);
        // Scaled up, not left in a corner: every pixel is the scene's.
        const Image image = readColour(*frame.target);
        ASSERT_EQ(image.width(), size.width);
        ASSERT_EQ(image.height(), size.height);
        std::size_t notRed = 0;
        for (int y = 0; y < image.height(); ++y) {
            for (int x = 0; x < image.width(); ++x) {
                const std::uint8_t* p = image.view().pixel(x, y);
                notRed += p[0] == 255 && p[1] == 0 && p[2] == 0 ? 0u : 1u;
            }
        }
        EXPECT_EQ(notRed, 0u) << size.width << "x" << size.height;
    }
}

TEST_F(FrameRendererGLTest, WithoutAPresetTheSceneRendersTheRequestAsItIs) {
    ParameterSet parameters = mScene.defaults();
    parameters.set("effects.ao_samples", 5.0);
    const RenderedFrame frame =
        mFrames.render({{320, 200}, std::nullopt, std::nullopt}, parameters);
    EXPECT_EQ(mScene.requests.back().size, (Extent{320, 200}));
    EXPECT_EQ(frame.target->size(), (Extent{320, 200}));
    EXPECT_FALSE(frame.jpegQuality.has_value());
    EXPECT_EQ(mScene.last->integer("effects.ao_samples"), 5);
}

TEST_F(FrameRendererGLTest, APresetSetsItsSamplesSizesAndJpegQuality) {
    const ParameterSet defaults = mScene.defaults();
    for (const QualityPreset preset :
         {QualityPreset::Low, QualityPreset::Medium, QualityPreset::High}) {
        const QualitySettings settings = qualitySettings(preset);
        const RenderedFrame frame = mFrames.render({{400, 300}, std::nullopt, preset}, defaults);
        EXPECT_EQ(frame.jpegQuality, settings.jpegQuality) << qualityPresetName(preset);
        EXPECT_EQ(mScene.last->integer("effects.ao_samples"), settings.aoSamples);
        EXPECT_EQ(mScene.last->integer("effects.dof_samples"), settings.dofSamples);
        // Sizes in pixels shrink with the frame, so it keeps its look.
        EXPECT_DOUBLE_EQ(mScene.last->number("membrane.contour_width"),
                         defaults.number("membrane.contour_width") *
                             static_cast<double>(settings.resolutionScale));
    }
    EXPECT_EQ(qualitySettings(QualityPreset::Low).jpegQuality, 75);
}

TEST_F(FrameRendererGLTest, TheFramingCameraIsComputedOncePerAspect) {
    const ParameterSet defaults = mScene.defaults();
    mFrames.render({{640, 360}, std::nullopt, std::nullopt}, defaults);
    mFrames.render({{1280, 720}, std::nullopt, QualityPreset::Medium}, defaults);
    mFrames.render({{640, 360}, std::nullopt, QualityPreset::Low}, defaults);
    EXPECT_EQ(mScene.framingCameras, 1);
    const Camera wide = mScene.framingCamera(FrameRenderer::FRAMING_FOV_DEG, 640.0f / 360.0f);
    for (const SceneFrameRequest& request : mScene.requests) {
        EXPECT_TRUE(sameCamera(request.camera, wide));
    }
    EXPECT_TRUE(sameCamera(mFrames.framingCamera({1920, 1080}), wide));

    const int before = mScene.framingCameras;
    mFrames.render({{100, 100}, std::nullopt, std::nullopt}, defaults);
    EXPECT_EQ(mScene.framingCameras, before + 1); // another aspect
    EXPECT_FALSE(sameCamera(mScene.requests.back().camera, wide));

    // A camera of the request's own is used as it is.
    Camera own = wide;
    own.eye = {3.0f, 4.0f, 5.0f};
    own.fovDeg = 25.0f;
    mFrames.render({{640, 360}, own, QualityPreset::Low}, defaults);
    EXPECT_TRUE(sameCamera(mScene.requests.back().camera, own));
    EXPECT_EQ(mScene.framingCameras, before + 1);
}

TEST_F(FrameRendererGLTest, TheFramingCamerasFieldOfViewIsTheHosts) {
    FrameRenderer narrow(mScene, *mCell, 20.0f);
    EXPECT_EQ(narrow.framingCamera({640, 360}).fovDeg, 20.0f);
    EXPECT_EQ(mFrames.framingCamera({640, 360}).fovDeg, FrameRenderer::FRAMING_FOV_DEG);
}

// Preset high renders at full size with the schema's defaults where they
// show: 16 AO samples and a 0.1 µm volume step are the defaults, and its 32
// DOF samples (16 by default) count only while depth of field is on, which
// it is not by default. So a high frame of the defaults is the plain one, to
// the byte; with depth of field on the two differ, as the preset means to.
TEST_F(FrameRendererGLTest, PresetHighOfTheDefaultsIsThePlainRender) {
    ResourceManager resources{projectShaders()};
    CellScene scene(resources, mCell);
    FrameRenderer frames(scene, *mCell);
    const Extent size{160, 90};
    const ParameterSet defaults = scene.defaults();
    const Image plain =
        readColour(scene.render({size, scene.framingCamera(40.0f, 160.0f / 90.0f)}, defaults));
    const RenderedFrame high = frames.render({size, std::nullopt, QualityPreset::High}, defaults);
    EXPECT_EQ(high.renderedSize, size);
    EXPECT_EQ(high.jpegQuality, 90);
    EXPECT_EQ(test::differingPixels(readColour(*high.target), plain), 0u);
    const Image noPreset =
        readColour(*frames.render({size, std::nullopt, std::nullopt}, defaults).target);
    EXPECT_EQ(test::differingPixels(noPreset, plain), 0u);
}

} // namespace
} // namespace marion
