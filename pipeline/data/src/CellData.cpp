#include <marion/data/CellData.h>

#include <glm/common.hpp>

#include <algorithm>

namespace marion {

const CellLayer* CellData::find(std::string_view layerName) const noexcept {
    const auto it = std::find_if(layers.begin(), layers.end(), [layerName](const CellLayer& layer) {
        return layer.name == layerName;
    });
    return it == layers.end() ? nullptr : &*it;
}

Bounds CellData::bounds() const noexcept {
    bool any = false;
    Bounds all;
    const auto merge = [&](const Bounds& b) {
        all = any ? Bounds{glm::min(all.min, b.min), glm::max(all.max, b.max)} : b;
        any = true;
    };
    for (const CellLayer& layer : layers) {
        if (layer.mesh && layer.mesh->vertexCount() > 0) {
            merge(layer.mesh->bounds());
        } else if (layer.fibres && layer.fibres->vertexCount() > 0) {
            merge(layer.fibres->bounds());
        } else if (layer.volume) {
            const glm::vec3 origin = layer.volume->originUm();
            merge({origin, origin + (glm::vec3(layer.volume->dims()) - 1.0f) *
                                        layer.volume->voxelSizeUm()});
        }
    }
    return all;
}

} // namespace marion
