#pragma once
// The data scene of a cell (paper §3.2): the manifest's layers (or the
// built-in cell's), read and processed through the processed-data cache.

#include <marion/scene/Scene.h>

namespace marion {

class CellDataScene final : public DataScene {
public:
    [[nodiscard]] std::shared_ptr<const CellData>
    layers(const DataSceneInput& input) const override;
    [[nodiscard]] std::shared_ptr<const CellData> load(const DataSceneInput& input) const override;
};

} // namespace marion
