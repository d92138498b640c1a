# Scenes (paper §3.5, §4.2): the code modules that say what is shown, built as
# plugins on top of marion::pipeline and loaded by the hosts (marion-server,
# marion-render), which swap them while they run. Each plugin has one C entry
# point (marion/scene/ScenePlugin.h). The cell's scenes are also static
# libraries, so tests and benchmarks can drive them without a loader.

set(MARION_SCENE_DIR ${CMAKE_BINARY_DIR}/scenes CACHE INTERNAL "where the scene plugins are built")

# marion_scene_plugin(TARGET SOURCES <files> [LIBRARIES <targets>]
#                     [DEFINITIONS <defs>] [OUTPUT_DIRECTORY <dir>])
function(marion_scene_plugin target)
    cmake_parse_arguments(ARG "" "OUTPUT_DIRECTORY" "SOURCES;LIBRARIES;DEFINITIONS" ${ARGN})
    if(NOT ARG_OUTPUT_DIRECTORY)
        set(ARG_OUTPUT_DIRECTORY ${MARION_SCENE_DIR})
    endif()
    add_library(${target} MODULE ${ARG_SOURCES})
    target_link_libraries(${target} PRIVATE marion::pipeline ${ARG_LIBRARIES})
    target_compile_definitions(${target} PRIVATE ${ARG_DEFINITIONS})
    set_target_properties(${target} PROPERTIES
        PREFIX ""
        CXX_VISIBILITY_PRESET hidden
        VISIBILITY_INLINES_HIDDEN ON
        LIBRARY_OUTPUT_DIRECTORY ${ARG_OUTPUT_DIRECTORY})
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
        # GCC marks some template statics STB_GNU_UNIQUE, which makes the
        # dynamic loader refuse to unload the object: an old version would
        # stay mapped after every reload.
        target_compile_options(${target} PRIVATE -fno-gnu-unique)
    endif()
    marion_target_settings(${target})
endfunction()

function(marion_scene_library target)
    cmake_parse_arguments(ARG "" "" "SOURCES;LIBRARIES;INCLUDE" ${ARGN})
    add_library(${target} STATIC ${ARG_SOURCES})
    target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${ARG_INCLUDE}>)
    target_link_libraries(${target} PUBLIC marion::pipeline PRIVATE ${ARG_LIBRARIES})
    set_target_properties(${target} PROPERTIES
        POSITION_INDEPENDENT_CODE ON
        CXX_VISIBILITY_PRESET hidden
        VISIBILITY_INLINES_HIDDEN ON)
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
        target_compile_options(${target} PRIVATE -fno-gnu-unique)
    endif()
    marion_target_settings(${target})
endfunction()

# The cell's render scene: the pass graph of every frame (docs/rendering.md).
marion_scene_library(marion_cell_render
    SOURCES cell-render/src/CellScene.cpp
    INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/cell-render/include
    LIBRARIES nlohmann_json::nlohmann_json)
marion_scene_plugin(marion-cell-render
    SOURCES cell-render/src/CellRenderPlugin.cpp
    LIBRARIES marion_cell_render)

# The cell's data scene: the manifest's layers, read and processed.
marion_scene_library(marion_cell_data
    SOURCES cell-data/src/CellDataScene.cpp
    INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/cell-data/include)
marion_scene_plugin(marion-cell-data
    SOURCES cell-data/src/CellDataPlugin.cpp
    LIBRARIES marion_cell_data)

add_custom_target(marion-scenes DEPENDS marion-cell-render marion-cell-data)

include(GNUInstallDirs)
install(TARGETS marion-cell-render marion-cell-data
    LIBRARY DESTINATION lib/marion/scenes) # where ScenePlugin::defaultDirectory() looks
