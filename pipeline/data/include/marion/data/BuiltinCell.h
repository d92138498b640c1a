#pragma once
// The built-in cell: a procedural, hiPSC-like cell that Marion shows when no
// manifest is given. It is emitted as noisy intensity volumes, like confocal
// channels, so the real processing path (threshold, iso-surface, skeleton,
// smoothing) runs on it: an irregular membrane about 20 µm across, an offset
// nucleus about 10 µm across, a few hundred branching mitochondria in the
// cytoplasm, and microtubules radiating from a centrosome beside the nucleus
// to the membrane. A fixed seed makes it the same on every machine.

#include <marion/core/Export.h>
#include <marion/data/Manifest.h>

#include <glm/vec3.hpp>

#include <cstdint>

namespace marion {

struct BuiltinCellOptions {
    std::uint64_t seed = 20180101;
    float voxelSizeUm = 0.1f; // isotropic sampling of the channels
    float sizeScale = 1.0f;   // 0.5 makes a cell half as wide (tests), organelle counts follow
    int mitochondria = 360;   // at sizeScale 1
    int microtubules = 160;   // at sizeScale 1
};

// The cell's ground truth, for tests and for placing the camera.
struct BuiltinCellGeometry {
    glm::vec3 centreUm{0.0f};        // of the membrane
    glm::vec3 membraneRadiiUm{0.0f}; // semi-axes before the surface noise
    glm::vec3 nucleusCentreUm{0.0f};
    glm::vec3 nucleusRadiiUm{0.0f};
    glm::vec3 centrosomeUm{0.0f};
    int mitochondria = 0; // organelles placed
    int microtubules = 0;
    double mitochondriaLengthUm = 0.0; // total centre-line length drawn
};

struct BuiltinCell {
    Manifest manifest; // layers membrane, nucleus, mitochondria, microtubules, dna
    BuiltinCellGeometry geometry;
};

// Describes the built-in cell. The channels are generated lazily, once, when
// the first layer that needs them is processed (a warm cache never does).
// Throws ConfigError for a voxel size or scale that is not positive, or a
// grid above 64 Mvoxel.
[[nodiscard]] MARION_EXPORT BuiltinCell makeBuiltinCell(const BuiltinCellOptions& options = {});

} // namespace marion
