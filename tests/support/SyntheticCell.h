#pragma once
// A small synthetic cell with every layer kind, for scene tests and goldens:
// a membrane ball (radius 5 µm) around an off-centre nucleus (radius 2),
// three rings of mitochondria centre-lines (vertices 0.1 µm apart) and a raw
// DNA volume of noisy blobs over the nucleus.

#include "SyntheticVolume.h"

#include <marion/data/CellData.h>
#include <marion/data/Mesh.h>

#include <glm/trigonometric.hpp>

#include <cmath>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace marion::test {

[[nodiscard]] inline std::shared_ptr<const Mesh> ball(glm::vec3 centre, float radius) {
    Mesh mesh = makeIcosphere(4, radius);
    mesh.positions.forEachBlock([centre](std::span<glm::vec3> block, std::size_t) {
        for (glm::vec3& p : block) {
            p += centre;
        }
    });
    return std::make_shared<const Mesh>(std::move(mesh));
}

// Rings of centre-line vertices 0.1 µm apart around the nucleus, and
// `singles` fibres of one vertex.
[[nodiscard]] inline std::shared_ptr<const FibreSet> fibreRings(int rings, int singles) {
    auto set = std::make_shared<FibreSet>();
    std::uint32_t id = 0;
    for (int r = 0; r < rings; ++r) {
        std::vector<glm::vec3> points;
        const float radius = 3.0f + 0.4f * static_cast<float>(r);
        const float z = -1.0f + 0.8f * static_cast<float>(r);
        for (int i = 0; i < 120; ++i) {
            const float a = glm::radians(3.0f * static_cast<float>(i));
            points.emplace_back(radius * std::cos(a), radius * std::sin(a), z);
        }
        set->addFibre(id++, points);
    }
    for (int s = 0; s < singles; ++s) {
        const glm::vec3 p(-3.0f, -1.0f + static_cast<float>(s), 1.5f);
        set->addFibre(id++, std::span<const glm::vec3>(&p, 1));
    }
    return set;
}

// A membrane (radius 5) around a nucleus (radius 2), mitochondria rings, a
// raw DNA volume over the nucleus.
[[nodiscard]] inline std::shared_ptr<const CellData> makeTestCell(int singles = 0) {
    auto data = std::make_shared<CellData>();
    data->name = "pipeline";
    data->layers.push_back(
        {"membrane", LayerKind::Surface, ball(glm::vec3(0.0f), 5.0f), {}, {}, "membrane-v1"});
    data->layers.push_back(
        {"nucleus", LayerKind::Surface, ball({1.0f, 0.0f, 0.5f}, 2.0f), {}, {}, "nucleus-v1"});
    data->layers.push_back({"mitochondria",
                            LayerKind::Fibres,
                            {},
                            fibreRings(3, singles),
                            {},
                            "mito-v" + std::to_string(singles)});
    data->layers.push_back({"dna",
                            LayerKind::Volume,
                            {},
                            {},
                            std::make_shared<const Volume>(makeBlobVolume(
                                {40, 40, 20}, {0.1f, 0.1f, 0.2f}, {-1.0f, -2.0f, -1.5f})),
                            "dna-v1"});
    return data;
}

} // namespace marion::test
