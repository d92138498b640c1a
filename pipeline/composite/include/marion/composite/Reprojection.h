#pragma once
// Image-space reprojection (paper §7, the smart cache): a frame rendered
// from one camera, with its depth, warped to fit a nearby camera, far more
// cheaply than rendering it. Each source pixel is back-projected through its
// depth into the new view, nearest in front (splatted by a compute shader,
// or drawn as a mesh over the pixels: WarpMethod); background (no depth)
// travels as directions. Occluding edges tear rather than stretch, so what
// they uncover is a hole; holes (those disocclusions, the edge that came
// into view) are filled from their farthest covered neighbour, the side a
// disocclusion uncovers, and
// counted (those filled from geometry apart: from the background, a hole is
// most likely right), so a host can refuse a warp that invents too much.
//
// Depths travel in 16 bits (DepthCode): the log of the linear depth
// relative to the camera's distance to its target, which keeps 2e-4 of
// relative precision from a thousandth to a thousand times that distance.

#include <marion/core/Export.h>
#include <marion/core/Image.h>
#include <marion/gl/GlObject.h>
#include <marion/gl/RenderTarget.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/Camera.h>

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

namespace marion {

// 16-bit codes of linear depth (µm along the view axis) relative to a
// camera's distance to its target: 0 is empty (nothing there, or a value
// that is not a positive finite depth under EMPTY_DEPTH); 1..65535 cover
// distance x [MIN_RATIO, MAX_RATIO] logarithmically, clamped at both ends.
struct DepthCode {
    static constexpr float MIN_RATIO = 1.0e-3f;
    static constexpr float MAX_RATIO = 1.0e3f;
    static constexpr std::uint16_t EMPTY = 0;

    [[nodiscard]] MARION_EXPORT static std::uint16_t encode(float depth, float distance) noexcept;
    // The depth of `code` (infinity for EMPTY).
    [[nodiscard]] MARION_EXPORT static float decode(std::uint16_t code, float distance) noexcept;
    // The distance codes are relative to: |eye - target|.
    [[nodiscard]] MARION_EXPORT static float distanceOf(const Camera& camera) noexcept;
};

// How far apart two cameras are, as reprojection cares: `degrees`, the
// largest of the angle between their view directions, the angle at the
// first's target between their eyes, and the angle between their up
// vectors (a pan, an orbit, a roll); `dolly`, |ln| of the ratio of their
// distances to the first's target; and whether their fields of view differ
// (a reprojection keeps the field of view).
struct CameraOffset {
    double degrees = 0.0;
    double dolly = 0.0;
    bool sameFov = true;
    // Within `maxDegrees` and `maxDolly`, with the same field of view.
    [[nodiscard]] bool within(double maxDegrees, double maxDolly) const noexcept {
        return sameFov && degrees <= maxDegrees && dolly <= maxDolly;
    }
};
[[nodiscard]] MARION_EXPORT CameraOffset cameraOffset(const Camera& from,
                                                      const Camera& to) noexcept;

// A rendered frame as the cache keeps it.
struct ReprojectionSource {
    ImageView colour;                     // RGBA8, either row order: the frame as sent
    std::span<const std::uint16_t> depth; // DepthCode of each pixel, bottom-up rows
    Extent depthSize;                     // may be smaller than the colour (a preset's)
    Camera camera;                        // the frame was rendered with
};

// How source pixels reach the new view: as a mesh (points and triangles
// through the rasteriser, colour resampled between them; about 1 dB more
// exact), or splatted by a compute shader, each pixel to the nearest target
// pixel or a block of them when it came nearer (on llvmpipe a quarter of
// the mesh's time, where vertex work runs on the CPU).
enum class WarpMethod : std::uint8_t { Mesh, Splat };

// The warp's accuracy against its cost; the defaults are chosen from
// bench/reprojection's study (bench/README.md, "Reprojection"): the splat,
// since the warp must cost far less than the frame everywhere; for the
// mesh, a grid step of 2 halves its time for 0.1 dB, a tear of 0.2 gains
// 0.4 dB and invents half as much as 0.05, and the pixel points are worth
// 1 to 4 dB.
struct ReprojectionOptions {
    WarpMethod method = WarpMethod::Splat;
    int gridStepPx = 2;      // a mesh vertex every this many source pixels (1..16)
    float tear = 0.2f;       // a triangle whose depths differ by more than this
                             // fraction of the nearest is torn
    int fillRadiusPx = 8;    // the fill steps pixel by pixel this far, then doubles
    bool pixelPoints = true; // a point at every source pixel under the mesh: the pixels
                             // along torn edges keep their own colour
};

struct Reprojected {
    const RenderTarget* target = nullptr; // RGBA8 of the size asked; until the next call
    // The share of the frame's pixels no source pixel reached, which the
    // fill took from their neighbours; and of those the ones it took from
    // geometry rather than the background: what the warp invented.
    double holeFraction = 0.0;
    double inventedFraction = 0.0;
};

// Lives on one GL thread; its programs and targets are in `resources`.
class MARION_EXPORT FrameReprojector {
public:
    explicit FrameReprojector(ResourceManager& resources);
    ~FrameReprojector();
    FrameReprojector(const FrameReprojector&) = delete;
    FrameReprojector& operator=(const FrameReprojector&) = delete;

    // The DepthCode of every pixel of `linearDepth` (R32F of `size`, a
    // scene's depth output) for a frame rendered with `camera`, in GL's
    // bottom-up row order; encoded on the GPU, read back at once.
    [[nodiscard]] std::vector<std::uint16_t> encodeDepth(const gl::Texture& linearDepth,
                                                         Extent size, const Camera& camera);

    // `source` as seen by `camera`, `size` pixels, each hole filled from the
    // covered pixels found stepping out one pixel at a time up to
    // options.fillRadiusPx, then at doubling strides up to 512 (black when
    // none is). Throws ConfigError for an empty or mismatched source, a
    // camera Camera::validate() refuses or options out of range.
    [[nodiscard]] Reprojected reproject(const ReprojectionSource& source, const Camera& camera,
                                        Extent size, const ReprojectionOptions& options = {});

private:
    ResourceManager& mResources;
    std::unique_ptr<RenderTarget> mCodes; // encodeDepth's
    std::unique_ptr<RenderTarget> mSplat; // colour with coverage in alpha, and depth
    std::unique_ptr<RenderTarget> mOut;
    gl::Texture mColour{gl::NoCreate};
    Extent mColourSize;
    gl::Texture mDepth{gl::NoCreate};
    Extent mDepthSize;
    gl::Texture mKeys{gl::NoCreate}; // the splat's nearest key per target pixel (R32UI)
    Extent mKeysSize;
    gl::Texture mSplatColour{gl::NoCreate};
    Extent mSplatColourSize;
    gl::Buffer mHoles{gl::NoCreate};     // an atomic counter of unfilled pixels
    gl::VertexArray mMesh{gl::NoCreate}; // no attributes: the mesh is made from gl_VertexID
};

} // namespace marion
