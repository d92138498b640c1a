#pragma once
// Scenes (paper §3.5, §4.2): the code modules a host loads to show a cell.
// A data scene loads and processes the manifest's layers into a CellData; a
// render scene declares the render parameters and builds, in each worker's
// GL context, a SceneRenderer that turns a request and its parameters into a
// frame. Hosts (marion-server, marion-render) know scenes only through these
// interfaces; the scenes themselves are plugins (ScenePlugin.h) built from
// scenes/ on top of this library, so a running server can swap them.

#include <marion/core/Export.h>
#include <marion/data/CellData.h>
#include <marion/gl/RenderTarget.h>
#include <marion/gl/ResourceManager.h>
#include <marion/render/Camera.h>
#include <marion/scene/Parameters.h>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace marion {

// One frame to render: its size, the camera and, when given, the near and
// far planes (otherwise the scene fits them to the data). With `depth`, the
// frame's depth as well (what image-space reprojection of it needs).
struct SceneFrameRequest {
    Extent size{640, 360};
    Camera camera;
    std::optional<DepthRange> depthRange;
    bool depth = false;
};

// What a frame executed, pass by pass (marion-render --report).
struct FrameReport {
    struct Pass {
        std::string name;
        std::string layer;  // empty: none
        std::string effect; // empty: none
        double gpuMs = 0.0;
    };
    std::vector<Pass> passes; // in execution order
    std::vector<std::string> culled;
    double totalGpuMs = 0.0;
    std::string graphviz;
    // The pixels the frame's passes drew (FrameGraph::setRenderArea); the
    // whole frame for a scene that does not limit them.
    std::optional<PixelRect> renderArea;

    // {"passes": [{"name", "layer", "effect", "gpu_ms"}], "total_ms": ...,
    // "render_area": [x, y, width, height] or null} with null for a missing
    // layer or effect and for a GPU time the driver could not measure
    // (gpuMs < 0); the area's origin is the frame's bottom left.
    [[nodiscard]] MARION_EXPORT std::string toJson() const;
};

// When a render scene plays on a timeline (a story's chapter), where it
// starts and how long it lasts, in seconds.
struct SceneTimeline {
    double start = 0.0;
    double duration = 0.0;
};

// A render scene's per-context half: lives on one GL thread, owns what it
// creates in that thread's ResourceManager.
class MARION_EXPORT SceneRenderer {
public:
    virtual ~SceneRenderer();

    // The schema the parameters of render() must have been made from.
    [[nodiscard]] virtual std::shared_ptr<const ParameterSchema> schema() const = 0;
    // Every parameter at its default.
    [[nodiscard]] ParameterSet defaults() const { return ParameterSet(schema()); }

    // Renders one frame and returns the target holding it (RGBA8, sRGB
    // values, bottom-up rows); with request.depth, its colour attachment 1
    // holds the depth of the composited frame (R32F, linear µm along the
    // view axis, EMPTY_DEPTH of LayerPasses.h where nothing shows). Throws
    // ConfigError, before any GL call, for a request or parameters the scene
    // cannot render (saying which and why).
    virtual const RenderTarget& render(const SceneFrameRequest& request,
                                       const ParameterSet& parameters,
                                       FrameReport* report = nullptr) = 0;

    // A camera that frames the data, with vertical field of view `fovDeg`,
    // for an image of `aspect`.
    [[nodiscard]] virtual Camera framingCamera(float fovDeg, float aspect) const = 0;
};

// The render scene: CPU-side, shared by every worker.
class MARION_EXPORT RenderScene {
public:
    virtual ~RenderScene();

    // The render parameters for `cell`'s layers; depends on their names and
    // kinds only, so a host can answer with it before the data are processed.
    [[nodiscard]] virtual std::shared_ptr<const ParameterSchema>
    schema(const CellData& cell) const = 0;
    // Where the scene sits on a timeline, when it has one.
    [[nodiscard]] virtual std::optional<SceneTimeline> timeline() const { return std::nullopt; }
    // A renderer of `cell` in the GL context current on this thread, whose
    // programs and targets live in `resources`. Throws when it cannot be
    // built (a shader that does not compile: ShaderError).
    [[nodiscard]] virtual std::unique_ptr<SceneRenderer>
    createRenderer(ResourceManager& resources, std::shared_ptr<const CellData> cell) const = 0;
};

// What a data scene is asked to load.
struct DataSceneInput {
    std::filesystem::path manifest; // empty: the built-in cell
    std::filesystem::path cache;    // processed-data cache folder; empty: none
    std::uint64_t version = 1;      // CellData::version of what load() returns
};

// The data scene: loading and processing (paper §3.2).
class MARION_EXPORT DataScene {
public:
    virtual ~DataScene();

    // The layers' names and kinds, without reading or processing any data.
    // Throws IoError or DataFileError for a manifest that cannot be read.
    [[nodiscard]] virtual std::shared_ptr<const CellData>
    layers(const DataSceneInput& input) const = 0;
    // Every layer loaded and processed. Throws IoError, DataFileError or
    // LayerProcessingError saying which file or layer failed and why.
    [[nodiscard]] virtual std::shared_ptr<const CellData>
    load(const DataSceneInput& input) const = 0;
};

} // namespace marion
