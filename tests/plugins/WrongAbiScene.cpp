// A module that says it was built for the next scene ABI: a host must refuse
// it before calling anything else of it.

#include <marion/scene/ScenePlugin.h>

extern "C" __attribute__((visibility("default"))) const MarionSceneModule*
marion_scene_module(void) {
    static const MarionSceneModule module{MARION_SCENE_ABI_VERSION + 1u,
                                          static_cast<std::uint32_t>(__GXX_ABI_VERSION),
                                          MARION_PIPELINE_VERSION,
                                          "render",
                                          "wrong-abi",
                                          "built for another ABI",
                                          nullptr,
                                          nullptr};
    return &module;
}
