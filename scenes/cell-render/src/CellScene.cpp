#include <marion/composite/LayerCompositor.h>
#include <marion/composite/Present.h>
#include <marion/composite/ScreenSpaceEffects.h>
#include <marion/core/Error.h>
#include <marion/gl/ReversedZ.h>
#include <marion/render/LayerPasses.h>
#include <marion/render/MetaballRenderer.h>
#include <marion/render/SurfaceRenderer.h>
#include <marion/render/VolumeRenderer.h>
#include <marion/scenes/CellScene.h>

#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <glm/vector_relational.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

namespace marion {
namespace {

constexpr int MAX_EXTENT = 8192;

// The box of a cell's geometry points (mesh vertices, centre-line points)
// without isolated outliers: per axis from the 1st to the 99th percentile,
// grown by a tenth of that range on each side, so a cell's own extent is
// kept and a stray fibre far from it is not. nullopt without points.
std::optional<Bounds> robustBounds(const CellData& geometry) {
    std::vector<glm::vec3> points;
    std::size_t total = 0;
    for (const CellLayer& layer : geometry.layers) {
        total += layer.mesh ? layer.mesh->vertexCount()
                            : (layer.fibres ? layer.fibres->vertexCount() : 0);
    }
    if (total == 0) {
        return std::nullopt;
    }
    // Every point of up to 256 Ki, or an even sample of them.
    const std::size_t step = std::max<std::size_t>(1, total / (std::size_t{1} << 18));
    std::size_t index = 0;
    const auto sample = [&](const PagedArray<glm::vec3>& from) {
        from.forEachBlock([&](std::span<const glm::vec3> block, std::size_t) {
            for (const glm::vec3& p : block) {
                if (index++ % step == 0) {
                    points.push_back(p);
                }
            }
        });
    };
    for (const CellLayer& layer : geometry.layers) {
        if (layer.mesh) {
            sample(layer.mesh->positions);
        } else if (layer.fibres) {
            sample(layer.fibres->points());
        }
    }
    Bounds bounds;
    std::vector<float> axis(points.size());
    for (int a = 0; a < 3; ++a) {
        for (std::size_t i = 0; i < points.size(); ++i) {
            axis[i] = points[i][a];
        }
        const auto at = [&](double q) {
            const auto k = static_cast<std::size_t>(q * double(axis.size() - 1));
            std::nth_element(axis.begin(), axis.begin() + std::ptrdiff_t(k), axis.end());
            return axis[k];
        };
        const float lo = at(0.01);
        const float hi = at(0.99);
        const float grow = 0.1f * (hi - lo);
        bounds.min[a] = lo - grow;
        bounds.max[a] = hi + grow;
    }
    // The box of the points inside: a cell without outliers is framed
    // exactly as by its plain bounds.
    const auto inside = [&](glm::vec3 p) {
        return glm::all(glm::greaterThanEqual(p, bounds.min)) &&
               glm::all(glm::lessThanEqual(p, bounds.max));
    };
    Bounds kept{glm::vec3(std::numeric_limits<float>::max()),
                glm::vec3(std::numeric_limits<float>::lowest())};
    const auto keep = [&](const PagedArray<glm::vec3>& from) {
        from.forEachBlock([&](std::span<const glm::vec3> block, std::size_t) {
            for (const glm::vec3& p : block) {
                if (inside(p)) {
                    kept.min = glm::min(kept.min, p);
                    kept.max = glm::max(kept.max, p);
                }
            }
        });
    };
    for (const CellLayer& layer : geometry.layers) {
        if (layer.mesh) {
            keep(layer.mesh->positions);
        } else if (layer.fibres) {
            keep(layer.fibres->points());
        }
    }
    return kept;
}

#ifdef MARION_CELL_RENDER_VARIANT
// A second build of the scene that differs at a glance (the hot-reload tests
// swap it in): light paper instead of the dark background.
constexpr glm::vec3 BACKGROUND(0.86f, 0.84f, 0.78f);
#else
constexpr glm::vec3 BACKGROUND(0.105f, 0.118f, 0.149f);
#endif

// sRGB colours of the layers Marion knows by name; others take the palette.
struct Look {
    const char* name;
    glm::vec3 colour;
};
constexpr std::array<Look, 5> LOOKS{{
    {"membrane", {0.93f, 0.62f, 0.52f}},
    {"nucleus", {0.36f, 0.52f, 0.86f}},
    {"mitochondria", {0.45f, 0.78f, 0.35f}},
    {"microtubules", {0.85f, 0.85f, 0.80f}},
    {"dna", {0.70f, 0.50f, 0.95f}},
}};
constexpr std::array<glm::vec3, 6> PALETTE{{
    {0.95f, 0.75f, 0.30f},
    {0.40f, 0.80f, 0.85f},
    {0.90f, 0.45f, 0.60f},
    {0.55f, 0.65f, 0.35f},
    {0.65f, 0.55f, 0.85f},
    {0.85f, 0.60f, 0.40f},
}};

glm::vec3 defaultColour(const std::string& name, std::size_t index) {
    for (const Look& look : LOOKS) {
        if (name == look.name) {
            return look.colour;
        }
    }
    return PALETTE[index % PALETTE.size()];
}

glm::vec3 srgbToLinear(glm::vec3 c) {
    glm::vec3 out;
    for (int i = 0; i < 3; ++i) {
        out[i] = c[i] <= 0.04045f ? c[i] / 12.92f : std::pow((c[i] + 0.055f) / 1.055f, 2.4f);
    }
    return out;
}

void addCommon(ParameterSchema& schema, const std::string& layer, bool visible, double opacity,
               glm::vec3 colour) {
    schema.add({layer + ".visible", ParameterType::Bool, 0, 1, visible, layer, "show the layer"});
    schema.add({layer + ".opacity", ParameterType::Number, 0, 1, opacity, layer,
                "opacity; 0 hides the layer like visible = false"});
    schema.add({layer + ".colour", ParameterType::Colour, 0, 1, colour, layer, "colour (sRGB)"});
}

// The screen-space effects on the composite, in the order AO, fog, depth of
// field (ScreenSpaceEffects.h), then the frame presented into `target`; an
// effect at strength 0 adds no pass. Steps that work pixel by pixel join the
// pass before them: fog the AO's blur, presenting the last effect.
void addEffectsAndPresent(FrameGraph& graph, const EffectFrame& frame, const LayerOutput& composite,
                          const ParameterSet& parameters, const PresentTarget& target) {
    const auto strength = [&](const char* name) {
        return static_cast<float>(parameters.number(name));
    };
    const float ao = strength("effects.ambient_occlusion");
    const float dof = strength("effects.depth_of_field");
    std::optional<FogSettings> fog;
    if (const float density = strength("effects.fog"); density > 0.0f) {
        fog = FogSettings{density, srgbToLinear(parameters.colour("effects.background"))};
    }
    // The pass that presents: the last effect's, if any.
    const std::optional<PresentTarget> presentAfterFog =
        dof > 0.0f ? std::nullopt : std::optional<PresentTarget>(target);

    FrameResource colour = composite.colour;
    if (ao > 0.0f) {
        colour = addAmbientOcclusion(graph, frame, colour, composite.depth, ao,
                                     parameters.integer("effects.ao_samples"),
                                     strength("effects.ao_radius_um"), fog, presentAfterFog);
    } else if (fog) {
        colour = addFog(graph, frame, colour, composite.depth, *fog, presentAfterFog);
    }
    if (dof > 0.0f) {
        (void)addDepthOfField(graph, frame, colour, composite.depth, dof,
                              parameters.integer("effects.dof_samples"),
                              strength("effects.dof_focus_um"), target);
    } else if (ao <= 0.0f && !fog) {
        addPresentPass(graph, frame.resources, colour, target);
    }
}

} // namespace

std::shared_ptr<const ParameterSchema> makeCellSchema(const CellData& cell) {
    auto schema = std::make_shared<ParameterSchema>();
    for (std::size_t i = 0; i < cell.layers.size(); ++i) {
        const CellLayer& layer = cell.layers[i];
        const std::string& n = layer.name;
        const glm::vec3 colour = defaultColour(n, i);
        switch (layer.kind) {
        case LayerKind::Surface: {
            const bool membrane = n == "membrane";
            addCommon(*schema, n, true, membrane ? 0.7 : 0.95, colour);
            schema->add({n + ".fresnel", ParameterType::Number, 0, 8, membrane ? 3.0 : 0.0, n,
                         "Fresnel exponent: larger makes the middle clearer; 0 is flat"});
            schema->add({n + ".contour_width", ParameterType::Number, 0, 8, 1.5, n,
                         "contour line width in pixels; 0 draws none"});
            // On the dark default background the enclosing membrane is outlined
            // in a light line, the inner layers in a dark one.
            schema->add({n + ".contour_colour", ParameterType::Colour, 0, 1,
                         membrane ? glm::vec3(0.98f, 0.86f, 0.80f) : glm::vec3(0.05f, 0.06f, 0.14f),
                         n, "contour colour (sRGB)"});
            schema->add({n + ".tone", ParameterType::Number, 0, 1, n == "nucleus" ? 0.6 : 0.0, n,
                         "warm/cool illustration tone instead of plain lighting"});
            schema->add({n + ".halo_width", ParameterType::Number, 0, 16, 0.0, n,
                         "halo around the silhouette in pixels; 0 draws none"});
            schema->add({n + ".halo_colour", ParameterType::Colour, 0, 1, glm::vec3(1.0f), n,
                         "halo colour (sRGB)"});
            // Contour width 0 skips the contour pass (while there is no
            // halo, which the same pass draws); wider lines and halos read
            // more of the depth buffer a pixel.
            schema->hintFrameCost(n + ".contour_width", {{0.0, 8.0}, 0.0, {}});
            schema->hintFrameCost(n + ".halo_width", {{4.0, 16.0}, std::nullopt, {}});
            break;
        }
        case LayerKind::Fibres: {
            addCommon(*schema, n, true, 1.0, colour);
            schema->add({n + ".sphere_radius_um", ParameterType::Number, 0, 2,
                         n == "microtubules" ? 0.06 : 0.15, n,
                         "radius of the metaball sphere at every centre-line vertex (µm)"});
            schema->add({n + ".blur_radius", ParameterType::Number, 0, 32,
                         n == "microtubules" ? 3.0 : 6.0, n,
                         "radius of the trilateral normal blur in pixels; 0 skips it"});
            schema->add({n + ".lod_px", ParameterType::Number, 0, 4, 0.25, n,
                         "level of detail: how far in pixels the outline may move where "
                         "spheres closer than needed are left out; 0 draws every one"});
            // Bigger spheres cover more pixels; the blur reads 2r + 1 a pixel.
            schema->hintFrameCost(n + ".sphere_radius_um", {{0.5, 2.0}, std::nullopt, {}});
            schema->hintFrameCost(n + ".blur_radius", {{0.0, 32.0}, 0.0, {}});
            break;
        }
        case LayerKind::Volume: {
            addCommon(*schema, n, false, 1.0, colour);
            schema->add({n + ".window", ParameterType::Number, 0.001, 1, 0.6, n,
                         "width of the intensity window (of the data range)"});
            schema->add({n + ".level", ParameterType::Number, 0, 1, 0.5, n,
                         "centre of the intensity window (of the data range)"});
            schema->add({n + ".step_um", ParameterType::Number, 0.005, 5, 0.1, n,
                         "ray-marching step (µm)"});
            schema->add({n + ".surface_threshold", ParameterType::Number, 0.01, 1, 0.5, n,
                         "accumulated opacity at which the volume is sorted like a surface"});
            // Samples along a ray go as 1 / step.
            schema->hintFrameCost(n + ".step_um", {{0.025, 0.4}, std::nullopt, {}});
            break;
        }
        }
    }
    schema->add({"effects.ambient_occlusion", ParameterType::Number, 0, 1, 0.0, "effects",
                 "strength of screen-space ambient occlusion; 0 is off"});
    schema->add({"effects.ao_samples", ParameterType::Integer, 1, 64, 16.0, "effects",
                 "occlusion samples per pixel"});
    schema->add({"effects.ao_radius_um", ParameterType::Number, 0.01, 20, 1.0, "effects",
                 "occlusion radius (µm)"});
    schema->add({"effects.depth_of_field", ParameterType::Number, 0, 1, 0.0, "effects",
                 "strength of the depth-of-field blur; 0 is off"});
    schema->add({"effects.dof_samples", ParameterType::Integer, 1, 64, 16.0, "effects",
                 "depth-of-field samples"});
    schema->add({"effects.dof_focus_um", ParameterType::Number, 0, 1e6, 0.0, "effects",
                 "focus distance (µm); 0 focuses on the camera target"});
    schema->add(
        {"effects.fog", ParameterType::Number, 0, 1, 0.0, "effects", "fog density; 0 is off"});
    schema->add({"effects.background", ParameterType::Colour, 0, 1, BACKGROUND, "effects",
                 "background and fog colour (sRGB)"});
    // An effect at strength 0 runs no pass, at any other the same passes;
    // its sample count matters only while it is on.
    schema->hintFrameCost("effects.ambient_occlusion", {{1.0}, 0.0, {}});
    schema->hintFrameCost("effects.ao_samples",
                          {{4.0, 64.0}, std::nullopt, "effects.ambient_occlusion"});
    schema->hintFrameCost("effects.depth_of_field", {{1.0}, 0.0, {}});
    schema->hintFrameCost("effects.dof_samples",
                          {{4.0, 64.0}, std::nullopt, "effects.depth_of_field"});
    schema->hintFrameCost("effects.fog", {{1.0}, 0.0, {}});
    return schema;
}

CellScene::CellScene(ResourceManager& resources, std::shared_ptr<const CellData> cell)
    : mResources(resources)
    , mCell(std::move(cell))
    , mSchema(makeCellSchema(*mCell)) {}

Camera CellScene::framingCamera(float fovDeg, float aspect) const {
    // Frame the cell: the manifest's "cell" layer when it names one, else
    // the geometry (surfaces and fibres) without isolated outliers. A raw
    // volume's box holds margins around the cell and would push the camera
    // back; so would one stray fibre far from the rest.
    CellData geometry;
    std::optional<glm::vec3> cellCentre;
    if (const CellLayer* cell = mCell->find(mCell->cell);
        cell != nullptr && cell->mesh && cell->mesh->vertexCount() > 0) {
        geometry.layers.push_back(*cell);
        cellCentre = solidCentroid(*cell->mesh);
    } else {
        for (const CellLayer& layer : mCell->layers) {
            if (layer.kind != LayerKind::Volume) {
                geometry.layers.push_back(layer);
            }
        }
    }
    const std::optional<Bounds> robust = robustBounds(geometry);
    const Bounds bounds = robust ? *robust : mCell->bounds();
    // Back off along the viewing direction until every point of the geometry
    // (mesh vertices, centre-line points; the box corners when there are
    // none) projects inside 90 % of the frame. The box alone would leave a
    // round cell small: its corners lie sqrt(3) radii out.
    const glm::vec3 toEye = glm::normalize(glm::vec3(0.35f, -0.85f, 0.4f));
    const glm::vec3 up(0.0f, 0.0f, 1.0f);
    const glm::vec3 right = glm::normalize(glm::cross(up, toEye));
    const glm::vec3 trueUp = glm::cross(toEye, right);
    const float tanVertical = std::tan(glm::radians(fovDeg) * 0.5f) * 0.9f;
    const float tanHorizontal = tanVertical * aspect;
    // A named cell is centred on its centroid: the centre of its box lies
    // off it for a cell with a long arm (cell06: 8 % of the half frame).
    const glm::vec3 centre = cellCentre.value_or(bounds.centre());
    float distance = 1e-3f;
    const auto fit = [&](glm::vec3 p) {
        const glm::vec3 local = p - centre;
        const float towards = glm::dot(local, toEye);
        distance = std::max({distance, towards + std::abs(glm::dot(local, right)) / tanHorizontal,
                             towards + std::abs(glm::dot(local, trueUp)) / tanVertical});
    };
    const auto fitAll = [&](const PagedArray<glm::vec3>& points) {
        points.forEachBlock([&](std::span<const glm::vec3> block, std::size_t) {
            for (const glm::vec3& p : block) {
                if (glm::all(glm::greaterThanEqual(p, bounds.min)) &&
                    glm::all(glm::lessThanEqual(p, bounds.max))) {
                    fit(p);
                }
            }
        });
    };
    bool any = false;
    for (const CellLayer& layer : geometry.layers) {
        if (layer.mesh && layer.mesh->positions.size() > 0) {
            fitAll(layer.mesh->positions);
            any = true;
        } else if (layer.fibres && layer.fibres->vertexCount() > 0) {
            fitAll(layer.fibres->points());
            any = true;
        }
    }
    if (!any) {
        for (int corner = 0; corner < 8; ++corner) {
            fit({(corner & 1) != 0 ? bounds.max.x : bounds.min.x,
                 (corner & 2) != 0 ? bounds.max.y : bounds.min.y,
                 (corner & 4) != 0 ? bounds.max.z : bounds.min.z});
        }
    }
    Camera camera;
    camera.target = centre;
    camera.eye = camera.target + toEye * distance;
    camera.up = up;
    camera.fovDeg = fovDeg;
    return camera;
}

const RenderTarget& CellScene::render(const CellFrameRequest& request,
                                      const ParameterSet& parameters, FrameReport* report) {
    // Everything a request can get wrong is checked before any GL call.
    const Extent size = request.size;
    if (size.width < 1 || size.height < 1 || size.width > MAX_EXTENT || size.height > MAX_EXTENT) {
        throw ConfigError("frame size " + std::to_string(size.width) + "x" +
                          std::to_string(size.height) + " is outside 1x1.." +
                          std::to_string(MAX_EXTENT) + "x" + std::to_string(MAX_EXTENT));
    }
    request.camera.validate();
    if (request.depthRange) {
        const DepthRange r = *request.depthRange;
        if (!std::isfinite(r.nearPlane) || !std::isfinite(r.farPlane) || !(r.nearPlane > 0.0f) ||
            !(r.farPlane > r.nearPlane)) {
            throw ConfigError("depth range must satisfy 0 < near < far, not near " +
                              std::to_string(r.nearPlane) + ", far " + std::to_string(r.farPlane));
        }
    }
    if (&parameters.schema() != mSchema.get()) {
        throw ConfigError("the parameters were made for another scene's schema");
    }
    std::vector<const CellLayer*> visible;
    for (const CellLayer& layer : mCell->layers) {
        if (parameters.flag(layer.name + ".visible") &&
            parameters.number(layer.name + ".opacity") > 0.0) {
            visible.push_back(&layer);
        }
    }
    if (visible.size() > MAX_VISIBLE_LAYERS) {
        throw ConfigError(std::to_string(visible.size()) + " layers are visible; at most " +
                          std::to_string(MAX_VISIBLE_LAYERS) + " can be at once");
    }

    mResources.setOutputSize(size);
    const RenderTarget& output =
        request.depth
            ? mResources.renderTarget(
                  "cell/output+depth",
                  {{TextureFormat::RGBA8, TextureFormat::R32F}, std::nullopt, 1.0f})
            : mResources.renderTarget("cell/output", {{TextureFormat::RGBA8}, std::nullopt, 1.0f});
    const float aspect = static_cast<float>(size.width) / static_cast<float>(size.height);
    const Bounds bounds = mCell->bounds();
    const FrameView view = request.depthRange
                               ? makeReversedZFrameView(request.camera, aspect, *request.depthRange)
                               : makeReversedZFrameView(request.camera, aspect, bounds.centre(),
                                                        std::max(bounds.radius(), 1e-3f));
    const LayerFrame frame{view, size, mResources};

    FrameGraph graph;
    std::vector<LayerOutput> layers;
    for (const CellLayer* layer : visible) {
        const std::string& n = layer->name;
        switch (layer->kind) {
        case LayerKind::Surface: {
            SurfaceStyle style;
            style.colour = srgbToLinear(parameters.colour(n + ".colour"));
            style.opacity = static_cast<float>(parameters.number(n + ".opacity"));
            style.fresnel = static_cast<float>(parameters.number(n + ".fresnel"));
            style.contourWidthPx = static_cast<float>(parameters.number(n + ".contour_width"));
            style.contourColour = srgbToLinear(parameters.colour(n + ".contour_colour"));
            style.tone = static_cast<float>(parameters.number(n + ".tone"));
            style.haloWidthPx = static_cast<float>(parameters.number(n + ".halo_width"));
            style.haloColour = srgbToLinear(parameters.colour(n + ".halo_colour"));
            layers.push_back(
                SurfaceRenderer::addPasses(graph, frame, n, layer->key, *layer->mesh, style));
            break;
        }
        case LayerKind::Fibres: {
            FibreStyle style;
            style.colour = srgbToLinear(parameters.colour(n + ".colour"));
            style.opacity = static_cast<float>(parameters.number(n + ".opacity"));
            style.sphereRadiusUm = static_cast<float>(parameters.number(n + ".sphere_radius_um"));
            style.blurRadiusPx = static_cast<float>(parameters.number(n + ".blur_radius"));
            style.lodTolerancePx = static_cast<float>(parameters.number(n + ".lod_px"));
            if (style.sphereRadiusUm > 0.0f) {
                layers.push_back(MetaballRenderer::addPasses(graph, frame, n, layer->key,
                                                             *layer->fibres, style));
            }
            break;
        }
        case LayerKind::Volume: {
            VolumeStyle style;
            style.colour = srgbToLinear(parameters.colour(n + ".colour"));
            style.opacity = static_cast<float>(parameters.number(n + ".opacity"));
            style.window = static_cast<float>(parameters.number(n + ".window"));
            style.level = static_cast<float>(parameters.number(n + ".level"));
            style.stepUm = static_cast<float>(parameters.number(n + ".step_um"));
            style.surfaceThreshold =
                static_cast<float>(parameters.number(n + ".surface_threshold"));
            layers.push_back(
                VolumeRenderer::addPasses(graph, frame, n, layer->key, *layer->volume, style));
            break;
        }
        }
    }
    const LayerOutput composite = LayerCompositor::addPass(graph, mResources, size, layers);
    // Every pass of the frame draws only where a layer can show, which for a
    // cell framed whole is a fraction of the frame; the effects grow the area
    // by what they spread (depth of field), presenting fills the rest.
    graph.setRenderArea(composite.footprint);
    const PresentTarget target{
        graph.importTexture("output", {size, TextureFormat::RGBA8}, output.colour(0).id()),
        parameters.colour("effects.background")};
    addEffectsAndPresent(graph, {view, size, mResources, request.camera.target}, composite,
                         parameters, target);
    if (request.depth) {
        addDepthOutputPass(graph, mResources, composite.depth,
                           graph.importTexture("output-depth", {size, TextureFormat::R32F},
                                               output.colour(1).id()));
    }

    graph.compile();
    {
        const ReversedZScope reversed;
        graph.execute(mBackend);
    }
    mBackend.endFrame();
    if (report != nullptr) {
        *report = {};
        for (const FrameGraph::ExecutedPass& pass : graph.executedPasses(mBackend)) {
            report->passes.push_back(
                {pass.info.name, pass.info.layer, pass.info.effect, pass.gpuMs});
            report->totalGpuMs += std::max(0.0, pass.gpuMs);
        }
        report->culled = graph.culledPasses();
        report->renderArea = graph.renderArea();
        report->graphviz = graph.graphviz();
    }
    return output;
}

std::optional<SceneTimeline> CellRenderScene::timeline() const {
#ifdef MARION_CELL_RENDER_VARIANT
    return SceneTimeline{0.0, 12.0};
#else
    return std::nullopt;
#endif
}

std::shared_ptr<const ParameterSchema> CellRenderScene::schema(const CellData& cell) const {
    return makeCellSchema(cell);
}

std::unique_ptr<SceneRenderer>
CellRenderScene::createRenderer(ResourceManager& resources,
                                std::shared_ptr<const CellData> cell) const {
    return std::make_unique<CellScene>(resources, std::move(cell));
}

} // namespace marion
