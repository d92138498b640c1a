# marion::pipeline — the visualization layer as one shared library that host
# applications (marion-server, marion-render, scenes) link (paper §4.1). Its
# sub-folders follow the paper's stages; each adds its sources to this target.

add_library(marion_pipeline SHARED)
add_library(marion::pipeline ALIAS marion_pipeline)
set_target_properties(marion_pipeline PROPERTIES
    OUTPUT_NAME marion-pipeline
    VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR}
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON)

include(GenerateExportHeader)
generate_export_header(marion_pipeline
    BASE_NAME marion
    EXPORT_MACRO_NAME MARION_EXPORT
    EXPORT_FILE_NAME ${CMAKE_CURRENT_BINARY_DIR}/include/marion/core/Export.h)

# Every stage folder follows the same layout, so its sources are found by glob
# (CONFIGURE_DEPENDS re-runs the glob when files are added or removed).
set(MARION_PIPELINE_STAGES core data processing render composite scene)
foreach(stage IN LISTS MARION_PIPELINE_STAGES)
    file(GLOB stage_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/src/*.cpp)
    target_sources(marion_pipeline PRIVATE ${stage_sources})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/include)
        target_include_directories(marion_pipeline PUBLIC
            $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/${stage}/include>)
    endif()
endforeach()

target_include_directories(marion_pipeline
    PUBLIC
        $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
    PRIVATE
        ${CMAKE_CURRENT_SOURCE_DIR}/core/src)

target_link_libraries(marion_pipeline
    PUBLIC
        OpenGL::OpenGL
        glm::glm
    PRIVATE
        OpenGL::EGL
        PkgConfig::TurboJPEG
        PNG::PNG
        TIFF::TIFF
        PkgConfig::XXHash
        PkgConfig::Blosc
        PkgConfig::Zstd
        ZLIB::ZLIB
        pugixml::pugixml
        meshoptimizer::meshoptimizer
        nlohmann_json::nlohmann_json
        spdlog::spdlog
        Threads::Threads
        ${CMAKE_DL_LIBS})

target_compile_definitions(marion_pipeline
    PUBLIC
        # Scene plugins record the version they were built against (ScenePlugin.h).
        MARION_PIPELINE_VERSION="${PROJECT_VERSION}"
    PRIVATE
        MARION_SOURCE_SHADER_DIR="${MARION_SOURCE_SHADER_DIR}"
        MARION_BUILD_SCENE_DIR="${CMAKE_BINARY_DIR}/scenes")
marion_target_settings(marion_pipeline)

add_subdirectory(tools)

include(GNUInstallDirs)
install(TARGETS marion_pipeline LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
