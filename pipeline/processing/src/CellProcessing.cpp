#include "LayerRecipes.h"

#include <marion/core/ContentHash.h>
#include <marion/data/FibreFile.h>
#include <marion/data/MeshFile.h>
#include <marion/data/VolumeFile.h>
#include <marion/processing/CellBound.h>
#include <marion/processing/CellProcessing.h>
#include <marion/processing/ConnectedComponents.h>
#include <marion/processing/FibreProcessing.h>
#include <marion/processing/Gaussian.h>
#include <marion/processing/IsoSurface.h>
#include <marion/processing/MeshMeasures.h>
#include <marion/processing/Resample.h>
#include <marion/processing/Segmentation.h>
#include <marion/processing/Threshold.h>

#include <glm/common.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <optional>
#include <set>

namespace marion {
namespace {

using detail::centroidOf;
using detail::cropToContent;
using detail::fibresFromVolume;
using detail::finishFibres;
using detail::finishSurface;
using detail::fromVolume;
using detail::onGridOf;
using detail::threshold;
using detail::thresholdedMask;
using detail::voxelsIn;

using Clock = std::chrono::steady_clock;

glm::vec3 voxelScale(const Manifest& manifest, const LayerSpec& layer) {
    return layer.source.units == SourceUnits::Voxel ? *manifest.voxelSizeUm : glm::vec3(1.0f);
}

// Reads the volume channels the layers need, one pass per file.
class VolumeReads {
public:
    explicit VolumeReads(const Manifest& manifest)
        : mManifest(manifest) {
        for (const LayerSpec& layer : manifest.layers) {
            if (layer.source.kind == SourceKind::Volume ||
                layer.source.kind == SourceKind::Slices) {
                mWanted[fileOf(layer)].push_back(layer.source.channel);
            }
        }
    }

    std::shared_ptr<const Volume> get(const LayerSpec& layer) {
        if (layer.source.kind == SourceKind::Memory) {
            if (!mMemory.contains(layer.source.memoryKey)) {
                mMemory[layer.source.memoryKey] = layer.source.generate();
            }
            return mMemory[layer.source.memoryKey];
        }
        const File file = fileOf(layer);
        if (!mRead.contains(file)) {
            std::vector<int> channels = mWanted[file];
            std::sort(channels.begin(), channels.end());
            channels.erase(std::unique(channels.begin(), channels.end()), channels.end());
            const VolumeReadOptions options{.level = layer.source.level};
            const VolumeFileInfo info = inspectVolume(file.first, options);
            std::vector<Volume> volumes = readVolumeChannels(file.first, channels, options);
            // The manifest's voxel size is the finest level's: a coarser
            // level scales it as the file scales its levels.
            std::optional<glm::vec3> stated = mManifest.voxelSizeUm;
            if (stated && info.level != 0) {
                const VolumeFileInfo finest = inspectVolume(file.first, {.level = 0});
                *stated *= glm::vec3(finest.dims) / glm::vec3(info.dims);
            }
            for (std::size_t i = 0; i < channels.size(); ++i) {
                if (stated) {
                    volumes[i].setVoxelSizeUm(*stated);
                } else if (!info.voxelSizeUm) {
                    spdlog::warn(
                        "{} states no voxel size and the manifest gives none; assuming 1 µm",
                        file.first.string());
                }
                mRead[file][channels[i]] = std::make_shared<const Volume>(std::move(volumes[i]));
            }
        }
        return mRead[file].at(layer.source.channel);
    }

private:
    using File = std::pair<std::filesystem::path, int>; // path, level (-1: default)
    static File fileOf(const LayerSpec& layer) {
        return {layer.source.path, layer.source.level.value_or(-1)};
    }

    const Manifest& mManifest;
    std::map<File, std::vector<int>> mWanted;
    std::map<File, std::map<int, std::shared_ptr<const Volume>>> mRead;
    std::map<std::string, std::shared_ptr<const Volume>> mMemory;
};

// One processCell run: the layers' stages, each made once and only when a
// layer that is processed needs it.
class CellRun {
public:
    CellRun(const Manifest& manifest, CellData& cell)
        : mManifest(manifest)
        , mCell(cell)
        , mVolumes(manifest)
        , mObjects(manifest.layers.size()) {}

    // The layer as its recipe makes it, before its bound: "containing" asks
    // for another layer's object, which is made first (selectionOrder).
    const CellLayer& object(std::size_t i) {
        if (!mObjects[i]) {
            mObjects[i] = makeObject(i);
        }
        return *mObjects[i];
    }

    // The layer kept inside its bound, whose final product is `cell`'s (the
    // bound comes first in boundOrder, from the cache or processed).
    CellLayer finalLayer(std::size_t i) {
        const LayerSpec& layer = mManifest.layers[i];
        CellLayer out = object(i);
        mObjects[i].reset(); // the object's memory is the final's now
        if (layer.within.empty()) {
            return out;
        }
        const CellLayer* boundLayer = mCell.find(layer.within);
        const bool emptyBound =
            boundLayer == nullptr || !boundLayer->mesh || boundLayer->mesh->triangleCount() == 0;
        ClipReport report;
        const auto start = Clock::now();
        if (emptyBound) {
            spdlog::warn("layer \"{}\": its bound \"{}\" has no surface, so nothing of it is "
                         "inside: the layer is empty",
                         layer.name, layer.within);
            report.keptFraction = 0.0;
            if (out.mesh) {
                out.mesh = std::make_shared<const Mesh>();
            } else if (out.fibres) {
                out.fibres = std::make_shared<const FibreSet>();
            } else if (out.volume) {
                out.volume = std::make_shared<const Volume>(glm::ivec3(1), out.volume->type(),
                                                            out.volume->voxelSizeUm(),
                                                            out.volume->originUm());
            }
            return out;
        }
        const CellBound& bound = boundOf(layer);
        if (out.mesh) {
            out.mesh = std::make_shared<const Mesh>(bound.clip(*out.mesh, &report));
            if (report.piecesStraddling > 0 && fromVolume(layer.source)) {
                // A piece lies partly outside: made again from its mask cut
                // to the bound, a closed surface of the part inside. Only
                // then, as it costs the surface's recipe once more.
                Mesh cut = surfaceFromVolume(layer, &bound);
                finishSurface(cut, layer.recipe);
                spdlog::info("layer \"{}\": {} piece(s) lay partly outside \"{}\"; made "
                             "again from the mask inside it",
                             layer.name, report.piecesStraddling, layer.within);
                out.mesh = std::make_shared<const Mesh>(std::move(cut));
            }
        } else if (out.fibres) {
            FibreSet clipped = bound.clip(*out.fibres, &report);
            out.fibres = std::make_shared<const FibreSet>(
                removeShortFibres(clipped, layer.recipe.minLengthUm));
        } else if (out.volume) {
            out.volume = std::make_shared<const Volume>(bound.clip(*out.volume, &report));
        }
        spdlog::info("layer \"{}\" kept inside \"{}\" (margin {} µm): {:.1f} % kept, {} pieces "
                     "kept, {} dropped, in {:.2f} s",
                     layer.name, layer.within, layer.withinMarginUm, 100.0 * report.keptFraction,
                     report.piecesKept, report.piecesDropped,
                     std::chrono::duration<double>(Clock::now() - start).count());
        const bool empty = (out.mesh && out.mesh->triangleCount() == 0) ||
                           (out.fibres && out.fibres->vertexCount() == 0) ||
                           (out.volume && report.piecesKept == 0);
        if (empty) {
            spdlog::warn("layer \"{}\" lies wholly outside its bound \"{}\": it is empty",
                         layer.name, layer.within);
        }
        return out;
    }

private:
    std::unique_ptr<CellLayer> makeObject(std::size_t i) {
        const LayerSpec& layer = mManifest.layers[i];
        auto out = std::make_unique<CellLayer>();
        out->name = layer.name;
        out->kind = layer.kind;
        const Recipe& recipe = layer.recipe;
        switch (layer.kind) {
        case LayerKind::Surface: {
            Mesh mesh;
            if (fromVolume(layer.source)) {
                mesh = surfaceFromVolume(layer);
            } else {
                mesh = readMesh(layer.source.path);
                const glm::vec3 scale = voxelScale(mManifest, layer);
                if (scale != glm::vec3(1.0f)) {
                    mesh.positions.forEachBlock([scale](std::span<glm::vec3> block, std::size_t) {
                        for (glm::vec3& p : block) {
                            p *= scale;
                        }
                    });
                    mesh.normals.clear(); // a non-uniform scale bends normals: recompute them
                }
            }
            finishSurface(mesh, recipe);
            if (mesh.triangleCount() == 0) {
                spdlog::warn("layer \"{}\" has no surface (empty mask or mesh)", layer.name);
            }
            out->mesh = std::make_shared<const Mesh>(std::move(mesh));
            break;
        }
        case LayerKind::Fibres: {
            FibreSet fibres =
                fromVolume(layer.source)
                    ? fibresFromVolume(*mVolumes.get(layer), recipe, layer.name)
                    : transformFibres(readFibres(layer.source.path), voxelScale(mManifest, layer));
            out->fibres = std::make_shared<const FibreSet>(finishFibres(fibres, recipe));
            break;
        }
        case LayerKind::Volume: {
            std::shared_ptr<const Volume> volume = mVolumes.get(layer);
            if (recipe.smoothingUm != glm::vec3(0.0f)) {
                volume = std::make_shared<const Volume>(gaussianBlur(*volume, recipe.smoothingUm));
            }
            out->volume = std::move(volume);
            break;
        }
        }
        return out;
    }

    // The surface of a layer from its volume; with `bound`, of the part of
    // its selected mask inside the bound.
    Mesh surfaceFromVolume(const LayerSpec& layer, const CellBound* bound = nullptr) {
        const Volume& volume = *mVolumes.get(layer);
        const Recipe& recipe = layer.recipe;
        const Selection& select = layer.select;
        Volume mask(glm::ivec3(1), VoxelType::UInt8);
        if (select.mode == SelectMode::Label) {
            std::size_t count = 0;
            mask = labelMask(volume, select.label, &count);
            if (count == 0) {
                const ValueRange range = volume.valueRange();
                throw DataError("label " + std::to_string(select.label) + " does not occur in " +
                                layer.source.path.filename().string() + " (its values run " +
                                std::to_string(static_cast<long long>(range.min)) + " to " +
                                std::to_string(static_cast<long long>(range.max)) + ")");
            }
        } else {
            mask = binarize(volume, threshold(recipe, volume));
            if (recipe.minComponentUm3 > 0.0f) {
                mask = removeSmallComponents(mask, voxelsIn(recipe.minComponentUm3, mask),
                                             Connectivity::Face6);
            }
            if (!layer.seeds.empty()) {
                mask = splitBySeeds(layer, volume, mask);
            } else if (select.mode == SelectMode::Largest) {
                mask = keepLargestComponent(mask, Connectivity::Face6);
            } else if (select.mode != SelectMode::All) {
                const ComponentLabels regions = labelComponents(mask, Connectivity::Face6);
                mask = pick(layer, regions, mask);
            }
        }
        if (bound != nullptr) {
            auto& m = mask.voxels<std::uint8_t>();
            const glm::ivec3 d = mask.dims();
            for (int z = 0; z < d.z; ++z) {
                for (int y = 0; y < d.y; ++y) {
                    for (int x = 0; x < d.x; ++x) {
                        std::uint8_t& v = m[mask.index(x, y, z)];
                        if (v != 0 && !bound->contains(mask.originUm() +
                                                       glm::vec3(x, y, z) * mask.voxelSizeUm())) {
                            v = 0;
                        }
                    }
                }
            }
        }
        // Only the object's box (grown by the blur's reach) goes on: one
        // cell of a 30-cell field is a fiftieth of the stack.
        const float reach =
            4.0f * std::max({recipe.smoothingUm.x, recipe.smoothingUm.y, recipe.smoothingUm.z}) +
            recipe.resampleUm;
        mask = cropToContent(mask, reach);
        Volume field = gaussianBlur(mask, recipe.smoothingUm);
        if (recipe.resampleUm > 0.0f && field.voxelSizeUm() != glm::vec3(recipe.resampleUm)) {
            field = resampleVolume(field, glm::vec3(recipe.resampleUm));
        }
        return extractIsoSurface(field, recipe.isoValue);
    }

    // The seeded watershed's regions of `mask`, then the layer's selection.
    Volume splitBySeeds(const LayerSpec& layer, const Volume& volume, const Volume& mask) {
        const auto start = Clock::now();
        const LayerSpec& seedLayer = *mManifest.find(layer.seeds);
        ComponentLabels regions;
        try {
            // A seed layer selected by label reads an instance-label volume:
            // its objects are the seeds, touching nuclei too. Otherwise the
            // seeds are the components of its thresholded mask.
            const ComponentLabels seeds =
                seedLayer.select.mode == SelectMode::Label
                    ? instanceLabels(*mVolumes.get(seedLayer), mask)
                    : labelComponents(
                          onGridOf(thresholdedMask(*mVolumes.get(seedLayer), seedLayer), mask),
                          Connectivity::Full26);
            regions = seededWatershed(mask, seeds, layer.recipe.watershed, &volume);
        } catch (const DataError& error) {
            throw DataError("seeds from \"" + layer.seeds + "\": " + error.what());
        }
        spdlog::info("layer \"{}\": the seeds of \"{}\" split its mask into {} regions in "
                     "{:.2f} s",
                     layer.name, layer.seeds, regions.count(),
                     std::chrono::duration<double>(Clock::now() - start).count());
        if (layer.select.mode == SelectMode::All) {
            return allRegionsMask(regions, mask);
        }
        return pick(layer, regions, mask);
    }

    Volume pick(const LayerSpec& layer, const ComponentLabels& regions, const Volume& mask) {
        glm::vec3 point(0.0f);
        if (layer.select.mode == SelectMode::Containing) {
            const std::size_t other = static_cast<std::size_t>(mManifest.find(layer.select.layer) -
                                                               mManifest.layers.data());
            const std::optional<glm::vec3> centroid = centroidOf(object(other));
            if (!centroid) {
                throw DataError("\"" + layer.select.layer +
                                "\" is empty, so no object of this layer contains it");
            }
            point = *centroid;
        }
        const std::optional<std::uint32_t> label =
            pickRegion(regions, mask, layer.select.mode, point);
        if (!label) {
            return Volume(mask.dims(), VoxelType::UInt8, mask.voxelSizeUm(), mask.originUm());
        }
        return regionMask(regions, mask, *label);
    }

    const CellBound& boundOf(const LayerSpec& layer) {
        const auto key = std::make_pair(layer.within, layer.withinMarginUm);
        auto it = mBounds.find(key);
        if (it == mBounds.end()) {
            const auto start = Clock::now();
            const CellLayer& bound = *mCell.find(layer.within);
            auto made = std::make_unique<CellBound>(*bound.mesh, layer.withinMarginUm);
            if (made->boundaryEdges() > 0) {
                spdlog::warn("bound \"{}\" is not closed ({} boundary edges): inside is filled "
                             "only where its crossings pair up",
                             layer.within, made->boundaryEdges());
            }
            spdlog::info("bound \"{}\" + {} µm filled on a {:.3f} µm grid in {:.2f} s",
                         layer.within, layer.withinMarginUm, made->gridSpacingUm(),
                         std::chrono::duration<double>(Clock::now() - start).count());
            it = mBounds.emplace(key, std::move(made)).first;
        }
        return *it->second;
    }

    const Manifest& mManifest;
    CellData& mCell;
    VolumeReads mVolumes;
    std::vector<std::unique_ptr<CellLayer>> mObjects;
    std::map<std::pair<std::string, float>, std::unique_ptr<CellBound>> mBounds;
};

// The layers whose products `layer` depends on, transitively: its bound, the
// layer it selects by, its seeds.
void dependencies(const Manifest& manifest, const LayerSpec& layer, std::set<std::string>& out) {
    for (const std::string& name :
         {layer.within, layer.seeds,
          layer.select.mode == SelectMode::Containing ? layer.select.layer : std::string()}) {
        if (!name.empty() && out.insert(name).second) {
            if (const LayerSpec* other = manifest.find(name)) {
                dependencies(manifest, *other, out);
            }
        }
    }
}

// A layer's own inputs: its bytes, recipe and the voxel size.
std::string inputKey(const Manifest& manifest, const LayerSpec& layer) {
    ContentHash hash;
    hash.add(PROCESSING_VERSION).add(canonicalRecipe(layer));
    if (manifest.voxelSizeUm) {
        const glm::vec3 v = *manifest.voxelSizeUm;
        hash.add(nlohmann::json({v.x, v.y, v.z}).dump());
    } else {
        hash.add("voxel size from the files");
    }
    const LayerSource& source = layer.source;
    if (source.kind == SourceKind::Memory) {
        hash.add("memory").add(source.memoryKey);
    } else if (std::filesystem::is_directory(source.path)) {
        // Slice folders, and OME-Zarr folders with their chunk trees.
        std::vector<std::filesystem::path> files;
        for (const auto& entry : std::filesystem::recursive_directory_iterator(source.path)) {
            if (entry.is_regular_file()) {
                files.push_back(entry.path());
            }
        }
        std::sort(files.begin(), files.end());
        for (const auto& file : files) {
            hash.add(file.lexically_relative(source.path).generic_string()).addFile(file);
        }
    } else {
        hash.addFile(source.path);
    }
    return hash.hex();
}

} // namespace

LayerProcessingError::LayerProcessingError(std::string layer, const std::string& cause)
    : DataError("layer \"" + layer + "\": " + cause)
    , mLayer(std::move(layer)) {}

std::string layerKey(const Manifest& manifest, const LayerSpec& layer) {
    std::set<std::string> names;
    dependencies(manifest, layer, names);
    if (names.empty()) {
        return inputKey(manifest, layer);
    }
    ContentHash hash;
    hash.add(inputKey(manifest, layer));
    for (const std::string& name : names) {
        if (const LayerSpec* other = manifest.find(name); other != nullptr && other != &layer) {
            hash.add(name).add(inputKey(manifest, *other));
        }
    }
    return hash.hex();
}

std::unique_ptr<CellData> processCell(const Manifest& manifest, const ProcessedCache* cache,
                                      CellReport* report) {
    const auto start = Clock::now();
    auto cell = std::make_unique<CellData>();
    cell->name = manifest.name;
    cell->cell = manifest.cell;
    cell->layers.resize(manifest.layers.size());
    for (std::size_t i = 0; i < manifest.layers.size(); ++i) {
        cell->layers[i].name = manifest.layers[i].name;
        cell->layers[i].kind = manifest.layers[i].kind;
    }
    CellReport local;
    local.layers.resize(manifest.layers.size());

    // Keys and cache first, so the files of cached layers are never decoded.
    std::vector<bool> pending(manifest.layers.size(), false);
    std::vector<std::string> keys(manifest.layers.size());
    for (std::size_t i = 0; i < manifest.layers.size(); ++i) {
        const LayerSpec& layer = manifest.layers[i];
        local.layers[i].name = layer.name;
        try {
            keys[i] = layerKey(manifest, layer);
        } catch (const Error& error) {
            throw LayerProcessingError(layer.name, error.what());
        }
        if (cache != nullptr) {
            if (auto cached = cache->load(keys[i], layer.kind)) {
                cached->name = layer.name;
                cell->layers[i] = std::move(*cached);
                local.layers[i].fromCache = true;
                continue;
            }
        }
        pending[i] = true;
    }

    // Objects in selection order (a layer after the one it is picked by),
    // then each kept inside its bound in bound order (a bound before the
    // layers inside it).
    CellRun run(manifest, *cell);
    std::vector<std::size_t> order;
    std::vector<std::size_t> bounds;
    try {
        order = manifest.selectionOrder();
        bounds = manifest.boundOrder();
    } catch (const DataError& error) {
        throw LayerProcessingError(manifest.layers.front().name, error.what());
    }
    std::vector<double> seconds(manifest.layers.size(), 0.0);
    for (const std::size_t i : order) {
        if (!pending[i]) {
            continue;
        }
        const auto layerStart = Clock::now();
        try {
            (void)run.object(i);
        } catch (const Error& error) {
            throw LayerProcessingError(manifest.layers[i].name, error.what());
        }
        seconds[i] += std::chrono::duration<double>(Clock::now() - layerStart).count();
    }
    for (const std::size_t i : bounds) {
        if (!pending[i]) {
            continue;
        }
        const LayerSpec& layer = manifest.layers[i];
        const auto layerStart = Clock::now();
        try {
            cell->layers[i] = run.finalLayer(i);
        } catch (const Error& error) {
            throw LayerProcessingError(layer.name, error.what());
        }
        cell->layers[i].key = keys[i];
        local.layers[i].seconds =
            seconds[i] + std::chrono::duration<double>(Clock::now() - layerStart).count();
        spdlog::info("layer \"{}\" processed in {:.2f} s", layer.name, local.layers[i].seconds);
        if (cache != nullptr) {
            cache->store(cell->layers[i]);
        }
    }
    local.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    if (report != nullptr) {
        *report = std::move(local);
    }
    return cell;
}

std::string summarizeCell(const CellData& cell) {
    nlohmann::json layers = nlohmann::json::array();
    for (const CellLayer& layer : cell.layers) {
        nlohmann::json entry = {{"name", layer.name}, {"kind", layerKindName(layer.kind)}};
        if (layer.mesh) {
            const MeshMeasures measures = measureMesh(*layer.mesh);
            entry["vertices"] = layer.mesh->vertexCount();
            entry["triangles"] = layer.mesh->triangleCount();
            entry["area_um2"] = measures.areaUm2;
            entry["volume_um3"] = measures.volumeUm3;
            entry["watertight"] = measures.watertight;
        } else if (layer.fibres) {
            entry["fibres"] = layer.fibres->fibreCount();
            entry["vertices"] = layer.fibres->vertexCount();
            entry["total_length_um"] = layer.fibres->totalLength();
        } else if (layer.volume) {
            const glm::ivec3 d = layer.volume->dims();
            const ValueRange range = layer.volume->valueRange();
            const glm::vec3 v = layer.volume->voxelSizeUm();
            entry["dims"] = {d.x, d.y, d.z};
            entry["value_range"] = {range.min, range.max};
            entry["voxel_size_um"] = {v.x, v.y, v.z};
        }
        layers.push_back(std::move(entry));
    }
    return nlohmann::json({{"name", cell.name}, {"layers", layers}}).dump(2);
}

} // namespace marion
