# Scene plugins the tests load besides the real ones: a second build of the
# cell's render scene that differs visibly (hot reload), and plugins that
# fail each way a host must survive (wrong ABI, no entry point, a scene that
# throws while it starts). A corrupt file is written by the tests themselves.

set(MARION_TEST_PLUGIN_DIR ${CMAKE_CURRENT_BINARY_DIR} CACHE INTERNAL "where the test plugins are built")

marion_scene_plugin(marion-cell-render-variant
    SOURCES ${PROJECT_SOURCE_DIR}/scenes/cell-render/src/CellRenderPlugin.cpp
            ${PROJECT_SOURCE_DIR}/scenes/cell-render/src/CellScene.cpp
    LIBRARIES nlohmann_json::nlohmann_json
    DEFINITIONS MARION_CELL_RENDER_VARIANT=1
    OUTPUT_DIRECTORY ${MARION_TEST_PLUGIN_DIR})
target_include_directories(marion-cell-render-variant PRIVATE
    ${PROJECT_SOURCE_DIR}/scenes/cell-render/include)

marion_scene_plugin(marion-test-throwing-scene
    SOURCES ThrowingScene.cpp OUTPUT_DIRECTORY ${MARION_TEST_PLUGIN_DIR})
marion_scene_plugin(marion-test-wrong-abi-scene
    SOURCES WrongAbiScene.cpp OUTPUT_DIRECTORY ${MARION_TEST_PLUGIN_DIR})
marion_scene_plugin(marion-test-no-entry-scene
    SOURCES NoEntryScene.cpp OUTPUT_DIRECTORY ${MARION_TEST_PLUGIN_DIR})

add_custom_target(marion-test-plugins DEPENDS
    marion-cell-render-variant marion-test-throwing-scene marion-test-wrong-abi-scene
    marion-test-no-entry-scene)
