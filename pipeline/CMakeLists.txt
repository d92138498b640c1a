# The visualization layer (paper §4.1), one target per stage. Each stage
# folder holds include/marion/<stage>/ (what other stages may use) and src/
# (its own, never an include directory: its headers are included by quoted
# name from beside them). A stage target sees the include/ folders of the
# stages it declares and no others, so an undeclared dependency does not
# compile.
#
#   core        CPU-only base: errors, contract checks, file I/O, hashes,
#               parallel loops, fault injection, logging, file watching,
#               CPU images (libmarion-core, which the balancer links too)
#   gl          EGL devices and contexts, GL objects, render targets, frame
#               graph, shaders, resource manager, PBO read-back       (core)
#   codec       JPEG and PNG encoding, JPEG strips, H.264              (core)
#   data        readers and writers of cell data                      (core)
#   processing  filters, segmentation, meshes from volumes            (data)
#   render      the layers' renderers                (gl, data, processing)
#   composite   layer compositing, screen-space effects, present  (gl, render)
#   scene       scenes, parameters, stories, scene plugins  (gl, data, render)
#
# tests/layout/check_layout.py checks the same order on the #include lines.

# marion::core — its own shared library: the balancer and the server use it
# without the GL stages.
add_library(marion_core SHARED)
add_library(marion::core ALIAS marion_core)
file(GLOB core_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/src/*.cpp)
target_sources(marion_core PRIVATE ${core_sources})
set_target_properties(marion_core PROPERTIES
    OUTPUT_NAME marion-core
    VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR}
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON)

# One MARION_EXPORT for both libraries: on ELF it marks a symbol default
# visibility whichever library is being built.
include(GenerateExportHeader)
generate_export_header(marion_core
    BASE_NAME marion
    EXPORT_MACRO_NAME MARION_EXPORT
    EXPORT_FILE_NAME ${CMAKE_CURRENT_BINARY_DIR}/include/marion/core/Export.h)

target_include_directories(marion_core PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/core/include>
    $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>)
target_link_libraries(marion_core
    PUBLIC Threads::Threads
    PRIVATE PkgConfig::XXHash spdlog::spdlog)
marion_target_settings(marion_core)

# marion_stage(NAME [STAGES <stages>] [PUBLIC <targets>] [PRIVATE <targets>])
# The object library marion_NAME from NAME/src/*.cpp, built into
# libmarion-pipeline. STAGES are the stages NAME's code includes (core is
# always one); PUBLIC and PRIVATE are its other libraries, as for
# target_link_libraries.
set(MARION_PIPELINE_STAGES "")
function(marion_stage name)
    cmake_parse_arguments(ARG "" "" "STAGES;PUBLIC;PRIVATE" ${ARGN})
    set(target marion_${name})
    file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/src/*.cpp)
    add_library(${target} OBJECT ${sources})
    target_include_directories(${target} PUBLIC
        $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/${name}/include>)
    list(TRANSFORM ARG_STAGES PREPEND marion_)
    target_link_libraries(${target}
        PUBLIC marion_core ${ARG_STAGES} ${ARG_PUBLIC}
        PRIVATE ${ARG_PRIVATE})
    set_target_properties(${target} PROPERTIES
        POSITION_INDEPENDENT_CODE ON
        CXX_VISIBILITY_PRESET hidden
        VISIBILITY_INLINES_HIDDEN ON)
    marion_target_settings(${target})
    marion_unity_build(${target})
    set(MARION_PIPELINE_STAGES ${MARION_PIPELINE_STAGES} ${name} PARENT_SCOPE)
endfunction()

marion_stage(gl
    PUBLIC OpenGL::OpenGL
    PRIVATE OpenGL::EGL spdlog::spdlog)
target_compile_definitions(marion_gl PRIVATE MARION_SOURCE_SHADER_DIR="${MARION_SOURCE_SHADER_DIR}")

marion_stage(codec
    PRIVATE PkgConfig::TurboJPEG PNG::PNG PkgConfig::LibAV spdlog::spdlog)

marion_stage(data
    PUBLIC glm::glm
    PRIVATE TIFF::TIFF PNG::PNG PkgConfig::Blosc PkgConfig::Zstd ZLIB::ZLIB pugixml::pugixml
            nlohmann_json::nlohmann_json spdlog::spdlog)


marion_stage(processing
    STAGES data
    PRIVATE nlohmann_json::nlohmann_json spdlog::spdlog meshoptimizer::meshoptimizer)

marion_stage(render
    STAGES gl data processing
    PRIVATE spdlog::spdlog)

marion_stage(composite
    STAGES gl render)

marion_stage(scene
    STAGES gl data render
    PRIVATE nlohmann_json::nlohmann_json spdlog::spdlog ${CMAKE_DL_LIBS})
target_compile_definitions(marion_scene
    # Scene plugins record the version they were built against (ScenePlugin.h).
    PUBLIC MARION_PIPELINE_VERSION="${PROJECT_VERSION}"
    PRIVATE MARION_BUILD_SCENE_DIR="${CMAKE_BINARY_DIR}/scenes"
        # The cell's plugins, named once: by their targets in scenes/.
        MARION_DATA_SCENE_FILE="$<TARGET_FILE_NAME:marion-cell-data>"
        MARION_RENDER_SCENE_FILE="$<TARGET_FILE_NAME:marion-cell-render>")

# Under MARION_UNITY_BUILD these compile on their own: each has a file-local
# helper another file of its stage names too (Reader, mapForWriting,
# COLOUR/OPACITY), or a pimpl holding file-local types, which GCC refuses
# inside a batch (-Wsubobject-linkage).
set_source_files_properties(
    codec/src/ImageCodec.cpp codec/src/VideoCodec.cpp data/src/Manifest.cpp
    render/src/GpuMesh.cpp render/src/SurfaceRenderer.cpp render/src/VolumeRenderer.cpp
    TARGET_DIRECTORY marion_codec marion_data marion_render
    PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

# marion::pipeline — every stage but core as one shared library that host
# applications (marion-server, the programs in tools/, the scenes) link. The
# stages are linked privately, so their own libraries (libtiff, libpng, ...)
# stay the library's; what a host sees is every stage's include/ and
# compile definitions, core, GL and glm.
add_library(marion_pipeline SHARED)
add_library(marion::pipeline ALIAS marion_pipeline)
set_target_properties(marion_pipeline PROPERTIES
    OUTPUT_NAME marion-pipeline
    VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR}
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON)
foreach(stage IN LISTS MARION_PIPELINE_STAGES)
    target_link_libraries(marion_pipeline PRIVATE marion_${stage})
    target_include_directories(marion_pipeline INTERFACE
        $<TARGET_PROPERTY:marion_${stage},INTERFACE_INCLUDE_DIRECTORIES>)
    target_compile_definitions(marion_pipeline INTERFACE
        $<TARGET_PROPERTY:marion_${stage},INTERFACE_COMPILE_DEFINITIONS>)
endforeach()
target_link_libraries(marion_pipeline PUBLIC marion::core OpenGL::OpenGL glm::glm)
marion_target_settings(marion_pipeline)

include(GNUInstallDirs)
install(TARGETS marion_core marion_pipeline LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
