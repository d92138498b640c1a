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

target_sources(marion_pipeline PRIVATE
    # core: EGL devices and contexts, GL objects, resources, shaders, images
    core/src/Context.cpp
    core/src/Device.cpp
    core/src/Egl.cpp
    core/src/Error.cpp
    core/src/FileIo.cpp
    core/src/GlObject.cpp
    core/src/Image.cpp
    core/src/ImageCodec.cpp
    core/src/Logging.cpp
    core/src/PixelReadback.cpp
    core/src/RenderTarget.cpp
    core/src/ResourceManager.cpp
    core/src/ShaderProgram.cpp
    core/src/ShaderSource.cpp
    # data: meshes (volumes and fibres follow)
    data/src/Mesh.cpp
    # render: per-layer renderers
    render/src/Camera.cpp
    render/src/GpuMesh.cpp
    render/src/MeshRenderer.cpp
    # scene: what a frame shows
    scene/src/SphereScene.cpp)

target_include_directories(marion_pipeline
    PUBLIC
        $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/core/include>
        $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/data/include>
        $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/render/include>
        $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/scene/include>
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
        spdlog::spdlog
        Threads::Threads)

target_compile_definitions(marion_pipeline PRIVATE
    MARION_SOURCE_SHADER_DIR="${MARION_SOURCE_SHADER_DIR}")
marion_target_settings(marion_pipeline)

add_subdirectory(tools)

include(GNUInstallDirs)
install(TARGETS marion_pipeline LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
