// Fuzzes parseManifest (pipeline/data/include/marion/data/Manifest.h) with the
// input as the manifest's JSON text; it reads no files, so no file is made.
#include "FuzzSupport.h"

#include <marion/data/Manifest.h>

#include <cmath>
#include <set>
#include <string>
#include <string_view>

namespace {

using marion::fuzz::check;

void checkManifest(const marion::Manifest& manifest) {
    check(!manifest.name.empty(), "a manifest has a name");
    check(!manifest.layers.empty(), "a manifest has layers");
    if (manifest.voxelSizeUm) {
        const glm::vec3 v = *manifest.voxelSizeUm;
        check(marion::fuzz::finite(v) && v.x > 0.0f && v.y > 0.0f && v.z > 0.0f,
              "voxel_size_um is finite and positive");
    }
    std::set<std::string> names;
    for (const marion::LayerSpec& layer : manifest.layers) {
        check(!layer.name.empty() && layer.name.size() <= 64, "layer names are 1..64 characters");
        check(names.insert(layer.name).second, "layer names are unique");
        check(manifest.find(layer.name) != nullptr, "Manifest::find finds every layer");
        check(layer.source.path.is_absolute(), "source paths are absolute");
        check(layer.source.channel >= 0, "source channels are not negative");
        check(layer.source.units != marion::SourceUnits::Voxel || manifest.voxelSizeUm,
              "voxel units come with voxel_size_um");
        const marion::Recipe& r = layer.recipe;
        check(!r.threshold || std::isfinite(*r.threshold), "the threshold is finite");
        check(marion::fuzz::finite(r.smoothingUm) && std::isfinite(r.isoValue) &&
                  std::isfinite(r.resampleUm) && std::isfinite(r.minComponentUm3) &&
                  std::isfinite(r.minSpurUm) && std::isfinite(r.upsampleUm) &&
                  std::isfinite(r.fibreSmoothingUm) && std::isfinite(r.minLengthUm),
              "recipe numbers are finite");
        check(r.surfaceSmoothingIterations >= 0, "smoothing iterations are not negative");
        // The cache key of the recipe never fails for a parsed manifest.
        check(!marion::canonicalRecipe(layer).empty(), "canonicalRecipe gives text");
    }
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view json(reinterpret_cast<const char*>(data), size);
    try {
        checkManifest(marion::parseManifest(json, "/fuzz/cell", "fuzz.json"));
    } catch (const marion::DataFileError&) {
    } catch (...) {
        marion::fuzz::unexpectedException("parseManifest");
    }
    return 0;
}
