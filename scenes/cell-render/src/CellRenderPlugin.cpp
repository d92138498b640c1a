// The cell's render scene as a plugin: what marion-server and marion-render
// load to render a cell (scenes/README.md).

#include <marion/scene/ScenePlugin.h>
#include <marion/scenes/CellScene.h>

#ifdef MARION_CELL_RENDER_VARIANT
MARION_SCENE_PLUGIN(render, "cell", "illustrated cell (variant build: light background)",
                    marion::CellRenderScene)
#else
MARION_SCENE_PLUGIN(render, "cell",
                    "illustrated cell: Fresnel surfaces, metaball fibres, ray-cast volumes",
                    marion::CellRenderScene)
#endif
