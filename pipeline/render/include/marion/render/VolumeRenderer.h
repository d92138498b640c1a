#pragma once
// The "original data" view of a raw-data layer (paper §3.3): a full-screen
// ray cast through the volume's box, front to back with emission and
// absorption and no gradient lighting (confocal noise makes gradients
// useless), and a layer depth where the accumulated opacity first crosses the
// style's surface threshold, so the compositor sorts the volume like a
// surface (§3.4).

#include <marion/data/Volume.h>
#include <marion/gl/FrameGraph.h>
#include <marion/render/LayerPasses.h>

#include <string>

namespace marion {

class MARION_EXPORT VolumeRenderer {
public:
    // The shortest ray-marching step, as a fraction of the smallest voxel
    // side: finer steps only resample the same trilinear field.
    static constexpr float MIN_STEP_VOXELS = 0.125f;
    // Samples per ray at most; a longer ray takes longer steps, so a tiny
    // step or a huge box cannot stall the GPU.
    static constexpr int MAX_STEPS = 4096;

    // Adds the pass "<layer>.raycast" (PassInfo{name, layer, ""}): a
    // full-screen ray cast of `volume` through its box (the voxel centres
    // from origin to origin + (dims - 1) * voxelSize, plus half a voxel) seen
    // through frame.view. The GPU copy is made now, once per context, under
    // dataset ID "volume/" + key (a new version of the data needs a new key).
    // A volume with more voxels a side than the device's 3D textures allow
    // is uploaded re-sampled to fit (a warning says so). Returns the layer's
    // colour and depth. Throws GlError when the GPU is out of memory.
    [[nodiscard]] static LayerOutput addPasses(FrameGraph& graph, const LayerFrame& frame,
                                               const std::string& layer, const std::string& key,
                                               const Volume& volume, const VolumeStyle& style);
};

} // namespace marion
