// The cell's data scene as a plugin (scenes/README.md).

#include <marion/scene/ScenePlugin.h>
#include <marion/scenes/CellDataScene.h>

MARION_SCENE_PLUGIN(data, "cell", "a cell's manifest layers, loaded and processed",
                    marion::CellDataScene)
