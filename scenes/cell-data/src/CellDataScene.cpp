#include <marion/data/BuiltinCell.h>
#include <marion/data/Manifest.h>
#include <marion/data/ProcessedCache.h>
#include <marion/processing/CellProcessing.h>
#include <marion/scenes/CellDataScene.h>

namespace marion {

namespace {

Manifest manifestOf(const DataSceneInput& input) {
    return input.manifest.empty() ? makeBuiltinCell().manifest : readManifest(input.manifest);
}

} // namespace

std::shared_ptr<const CellData> CellDataScene::layers(const DataSceneInput& input) const {
    const Manifest manifest = manifestOf(input);
    auto cell = std::make_shared<CellData>();
    cell->name = manifest.name;
    cell->version = input.version;
    for (const LayerSpec& spec : manifest.layers) {
        cell->layers.push_back({spec.name, spec.kind, {}, {}, {}, {}});
    }
    return cell;
}

std::shared_ptr<const CellData> CellDataScene::load(const DataSceneInput& input) const {
    std::unique_ptr<ProcessedCache> cache;
    if (!input.cache.empty()) {
        cache = std::make_unique<ProcessedCache>(input.cache);
    }
    std::unique_ptr<CellData> cell = processCell(manifestOf(input), cache.get());
    cell->version = input.version;
    return cell;
}

} // namespace marion
