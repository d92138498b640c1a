#include <marion/core/ContentHash.h>
#include <marion/data/FibreFile.h>
#include <marion/data/MeshFile.h>
#include <marion/data/VolumeFile.h>
#include <marion/processing/CellProcessing.h>
#include <marion/processing/ConnectedComponents.h>
#include <marion/processing/FibreProcessing.h>
#include <marion/processing/Gaussian.h>
#include <marion/processing/IsoSurface.h>
#include <marion/processing/MeshMeasures.h>
#include <marion/processing/MeshSimplification.h>
#include <marion/processing/MeshSmoothing.h>
#include <marion/processing/Resample.h>
#include <marion/processing/Skeleton.h>
#include <marion/processing/Threshold.h>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

namespace marion {
namespace {

using Clock = std::chrono::steady_clock;

bool fromVolume(const LayerSource& source) {
    return source.kind == SourceKind::Volume || source.kind == SourceKind::Slices ||
           source.kind == SourceKind::Memory;
}

// Voxels in `um3` at the volume's voxel size, at least one.
std::size_t voxelsIn(float um3, const Volume& volume) {
    const glm::vec3 v = volume.voxelSizeUm();
    return std::max<std::size_t>(
        1, static_cast<std::size_t>(
               std::ceil(static_cast<double>(um3) / (double(v.x) * double(v.y) * double(v.z)))));
}

double threshold(const Recipe& recipe, const Volume& volume) {
    return recipe.threshold ? *recipe.threshold : otsuThreshold(volume);
}

Mesh surfaceFromVolume(const Volume& volume, const Recipe& recipe) {
    Volume mask = binarize(volume, threshold(recipe, volume));
    if (recipe.minComponentUm3 > 0.0f) {
        mask = removeSmallComponents(mask, voxelsIn(recipe.minComponentUm3, mask),
                                     Connectivity::Face6);
    }
    if (recipe.keepLargest) {
        mask = keepLargestComponent(mask, Connectivity::Face6);
    }
    Volume field = gaussianBlur(mask, recipe.smoothingUm);
    if (recipe.resampleUm > 0.0f && field.voxelSizeUm() != glm::vec3(recipe.resampleUm)) {
        field = resampleVolume(field, glm::vec3(recipe.resampleUm));
    }
    return extractIsoSurface(field, recipe.isoValue);
}

void finishSurface(Mesh& mesh, const Recipe& recipe) {
    if (mesh.normals.empty() && mesh.triangleCount() > 0) {
        computeVertexNormals(mesh);
    }
    if (recipe.surfaceSmoothingIterations > 0 && mesh.triangleCount() > 0) {
        taubinSmooth(mesh, recipe.surfaceSmoothingIterations);
    }
    if (recipe.targetTriangles > 0 && mesh.triangleCount() > recipe.targetTriangles) {
        mesh = simplifyMesh(mesh, recipe.targetTriangles);
    }
}

FibreSet fibresFromVolume(const Volume& volume, const Recipe& recipe) {
    const Volume field = gaussianBlur(volume, recipe.smoothingUm);
    Volume mask = binarize(field, threshold(recipe, field));
    if (recipe.minComponentUm3 > 0.0f) {
        mask = removeSmallComponents(mask, voxelsIn(recipe.minComponentUm3, mask),
                                     Connectivity::Full26);
    }
    return traceSkeleton(skeletonize(mask), {.minSpurLengthUm = recipe.minSpurUm});
}

FibreSet finishFibres(const FibreSet& fibres, const Recipe& recipe) {
    FibreSet out = removeShortFibres(fibres, recipe.minLengthUm);
    if (recipe.upsampleUm > 0.0f) {
        out = resampleFibres(out, recipe.upsampleUm);
    }
    return smoothFibres(out, recipe.fibreSmoothingUm);
}

glm::vec3 voxelScale(const Manifest& manifest, const LayerSpec& layer) {
    return layer.source.units == SourceUnits::Voxel ? *manifest.voxelSizeUm : glm::vec3(1.0f);
}

// Reads the volume channels the pending layers need, one pass per file.
class VolumeReads {
public:
    VolumeReads(const Manifest& manifest, const std::vector<const LayerSpec*>& pending)
        : mManifest(manifest) {
        for (const LayerSpec* layer : pending) {
            if (layer->source.kind == SourceKind::Volume ||
                layer->source.kind == SourceKind::Slices) {
                mWanted[layer->source.path].push_back(layer->source.channel);
            }
        }
    }

    std::shared_ptr<const Volume> get(const LayerSpec& layer) {
        if (layer.source.kind == SourceKind::Memory) {
            return layer.source.generate();
        }
        const auto& path = layer.source.path;
        if (!mRead.contains(path)) {
            std::vector<int> channels = mWanted[path];
            std::sort(channels.begin(), channels.end());
            channels.erase(std::unique(channels.begin(), channels.end()), channels.end());
            const VolumeFileInfo info = inspectVolume(path);
            std::vector<Volume> volumes = readVolumeChannels(path, channels);
            for (std::size_t i = 0; i < channels.size(); ++i) {
                if (mManifest.voxelSizeUm) {
                    volumes[i].setVoxelSizeUm(*mManifest.voxelSizeUm);
                } else if (!info.voxelSizeUm) {
                    spdlog::warn(
                        "{} states no voxel size and the manifest gives none; assuming 1 µm",
                        path.string());
                }
                mRead[path][channels[i]] = std::make_shared<const Volume>(std::move(volumes[i]));
            }
        }
        return mRead[path].at(layer.source.channel);
    }

private:
    const Manifest& mManifest;
    std::map<std::filesystem::path, std::vector<int>> mWanted;
    std::map<std::filesystem::path, std::map<int, std::shared_ptr<const Volume>>> mRead;
};

CellLayer processLayer(const Manifest& manifest, const LayerSpec& layer, VolumeReads& volumes) {
    CellLayer out;
    out.name = layer.name;
    out.kind = layer.kind;
    const Recipe& recipe = layer.recipe;
    switch (layer.kind) {
    case LayerKind::Surface: {
        Mesh mesh;
        if (fromVolume(layer.source)) {
            mesh = surfaceFromVolume(*volumes.get(layer), recipe);
        } else {
            mesh = readMesh(layer.source.path);
            const glm::vec3 scale = voxelScale(manifest, layer);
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
        out.mesh = std::make_shared<const Mesh>(std::move(mesh));
        break;
    }
    case LayerKind::Fibres: {
        FibreSet fibres = fromVolume(layer.source) ? fibresFromVolume(*volumes.get(layer), recipe)
                                                   : transformFibres(readFibres(layer.source.path),
                                                                     voxelScale(manifest, layer));
        out.fibres = std::make_shared<const FibreSet>(finishFibres(fibres, recipe));
        break;
    }
    case LayerKind::Volume: {
        std::shared_ptr<const Volume> volume = volumes.get(layer);
        if (recipe.smoothingUm != glm::vec3(0.0f)) {
            volume = std::make_shared<const Volume>(gaussianBlur(*volume, recipe.smoothingUm));
        }
        out.volume = std::move(volume);
        break;
    }
    }
    return out;
}

} // namespace

LayerProcessingError::LayerProcessingError(std::string layer, const std::string& cause)
    : DataError("layer \"" + layer + "\": " + cause)
    , mLayer(std::move(layer)) {}

std::string layerKey(const Manifest& manifest, const LayerSpec& layer) {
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
        std::vector<std::filesystem::path> files;
        for (const auto& entry : std::filesystem::directory_iterator(source.path)) {
            if (entry.is_regular_file()) {
                files.push_back(entry.path());
            }
        }
        std::sort(files.begin(), files.end());
        for (const auto& file : files) {
            hash.add(file.filename().string()).addFile(file);
        }
    } else {
        hash.addFile(source.path);
    }
    return hash.hex();
}

std::unique_ptr<CellData> processCell(const Manifest& manifest, const ProcessedCache* cache,
                                      CellReport* report) {
    const auto start = Clock::now();
    auto cell = std::make_unique<CellData>();
    cell->name = manifest.name;
    cell->layers.resize(manifest.layers.size());
    CellReport local;
    local.layers.resize(manifest.layers.size());

    // Keys and cache first, so the files of cached layers are never decoded.
    std::vector<const LayerSpec*> pending;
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
        pending.push_back(&layer);
    }

    VolumeReads volumes(manifest, pending);
    for (std::size_t i = 0; i < manifest.layers.size(); ++i) {
        if (local.layers[i].fromCache) {
            continue;
        }
        const LayerSpec& layer = manifest.layers[i];
        const auto layerStart = Clock::now();
        try {
            cell->layers[i] = processLayer(manifest, layer, volumes);
        } catch (const Error& error) {
            throw LayerProcessingError(layer.name, error.what());
        }
        cell->layers[i].key = keys[i];
        local.layers[i].seconds = std::chrono::duration<double>(Clock::now() - layerStart).count();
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
