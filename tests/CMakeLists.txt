# Tests mirror the modules: tests/<module>/ holds the tests of one module
# (pipeline/<stage>, scenes, balancer, server) and builds one binary,
# marion-<module>-tests, which ctest runs a GoogleTest suite at a time (one
# ctest test per suite, cmake/MarionGTestSuites.cmake; `ctest -R FooTest`
# runs one). The tiers are ctest labels:
#   unit    CPU only (FooTest)
#   gl      needs an EGL context (FooGLTest)
#   golden  compares rendered images with reviewed baselines (tests/golden)
#   realdata  the real cells of ../shared/data (tests/realdata)
#   server  runs the server programs (tests/server/*.py, tests/cli)
#   browser drives the web client in headless Chromium (with the web client)

add_library(marion_test_support STATIC
    support/GoldenImage.cpp support/LayerTestHarness.cpp support/TestSupport.cpp)
target_include_directories(marion_test_support PUBLIC support)
# libtiff and libpng are private to the pipeline; the tests write their own
# TIFF and PNG inputs with them.
target_link_libraries(marion_test_support PUBLIC marion::pipeline GTest::gtest TIFF::TIFF PNG::PNG)
target_compile_definitions(marion_test_support PUBLIC
    MARION_TEST_SHADER_DIR="${MARION_SOURCE_SHADER_DIR}"
    MARION_GOLDEN_BASELINE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/golden/baselines"
    MARION_GOLDEN_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}/golden-output"
    MARION_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    MARION_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
marion_target_settings(marion_test_support)
target_compile_options(marion_test_support PRIVATE ${MARION_TEST_OPTIMIZATION})

# marion_test(NAME [LABELS <labels>] [GL_LABELS <labels>] SOURCES <files>
#             [LIBRARIES <targets>] [SLOW <regex>])
# LABELS go to the CPU tests, GL_LABELS to suites named *GLTest or *GL*Test (default:
# gl). SLOW names the tests (a regex on their names) that process the
# full-size built-in cell where the other tests of the same code use small
# data: minutes in a sanitizer build, so they get the label full-scale as
# well, which the sanitizer presets leave out, and a high COST starts them
# first on a fresh build tree, so none is left running alone at the end.
# REAL_DATA names the tests that read whole files of ../shared/data: they get
# the label realdata as well (the sanitizer presets leave it out; the fuzz
# targets and the synthetic files run the same readers there). The tests
# SLOW and REAL_DATA name run alone (ctest test Suite.Test), the rest of
# their suites together.
function(marion_test name)
    cmake_parse_arguments(ARG "" "SLOW;REAL_DATA" "LABELS;GL_LABELS;SOURCES;LIBRARIES" ${ARGN})
    if(NOT ARG_LABELS)
        set(ARG_LABELS unit)
    endif()
    if(NOT ARG_GL_LABELS)
        set(ARG_GL_LABELS gl)
    endif()
    add_executable(${name} ${ARG_SOURCES})
    target_link_libraries(${name} PRIVATE marion_test_support GTest::gtest_main ${ARG_LIBRARIES})
    marion_target_settings(${name})
    target_compile_options(${name} PRIVATE ${MARION_TEST_OPTIMIZATION})
    marion_unity_build(${name})
    # One ctest test per GoogleTest suite, found when ctest runs
    # (cmake/MarionGTestSuites.cmake).
    set(discovery "${CMAKE_CURRENT_BINARY_DIR}/${name}_suites.cmake")
    file(GENERATE OUTPUT "${discovery}" CONTENT
        "set(marion_exe [==[$<TARGET_FILE:${name}>]==])
set(marion_dir [==[${CMAKE_CURRENT_BINARY_DIR}]==])
set(marion_labels [==[${ARG_LABELS}]==])
set(marion_gl_labels [==[${ARG_GL_LABELS}]==])
set(marion_slow [==[${ARG_SLOW}]==])
set(marion_real_data [==[${ARG_REAL_DATA}]==])
include([==[${PROJECT_SOURCE_DIR}/cmake/MarionGTestSuites.cmake]==])
")
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${discovery}")
    # marion-cpu-tests builds every binary with unit or server tests on the
    # CPU: what the ThreadSanitizer tier runs (deploy/quickstart.sh).
    if(ARG_LABELS MATCHES "^(unit|server)$")
        foreach(source IN LISTS ARG_SOURCES)
            get_filename_component(stem "${source}" NAME_WE)
            if(NOT stem MATCHES "GLTest$")
                add_dependencies(marion-cpu-tests ${name})
                break()
            endif()
        endforeach()
    endif()
endfunction()
add_custom_target(marion-cpu-tests)

add_subdirectory(plugins)
# Where the tests find the scene plugins (ScenePluginTest, the server tests).
target_compile_definitions(marion_test_support PUBLIC
    MARION_TEST_SCENE_DIR="${MARION_SCENE_DIR}"
    MARION_TEST_PLUGIN_DIR="${MARION_TEST_PLUGIN_DIR}")

# Under MARION_UNITY_BUILD these files compile on their own: each has a
# file-local helper or constant (contains, dataFileError, expectError,
# readBytes, schema, VOXEL, cell, BACKGROUND, ...) that another file of its
# module defines too, which one unity file cannot hold twice (ScenePluginTest:
# g++ takes its fixture in an anonymous namespace for one from a header).
set_source_files_properties(
    data/MeshFileTest.cpp processing/MeshMeasuresTest.cpp processing/MeshSimplificationTest.cpp
    server/ProtocolTest.cpp processing/TubenessTest.cpp data/VolumeSliceFolderTest.cpp
    data/ZarrReaderTest.cpp scene/ScenePluginTest.cpp scene/ScenePluginGLTest.cpp
    composite/ScreenSpaceEffectsGLTest.cpp
    PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

# marion_module_tests(MODULE [...]): marion-MODULE-tests from tests/MODULE/*Test.cpp;
# the rest as marion_test takes it. Adding a test file needs no edit here.
function(marion_module_tests module)
    file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*Test.cpp)
    marion_test(marion-${module}-tests SOURCES ${sources} ${ARGN})
endfunction()

marion_module_tests(support) # the tests' own helpers (golden-image comparison)
marion_module_tests(core)
marion_module_tests(codec LIBRARIES JPEG::JPEG)
marion_module_tests(data REAL_DATA "^[A-Za-z]+Test\\.Allen")
marion_module_tests(processing
    SLOW "^BuiltinCellProcessingTest\\.MitochondriaAreAtThePapersScale$")
marion_module_tests(gl)
marion_module_tests(render)
marion_module_tests(composite)
marion_module_tests(scene LIBRARIES marion_cell_render)
marion_module_tests(scenes LIBRARIES marion_cell_render)
marion_module_tests(balancer LIBRARIES marion::balancer)
# spdlog: the WebSocket session's definitions, instantiated by its test, log.
marion_module_tests(server LIBRARIES marion::server marion_cell_render spdlog::spdlog)
# The server's modules (protocol, metrics, frame cache, write queue, ...) are
# checked from inside: the server's src/ folders for these tests only.
target_include_directories(marion-server-tests PRIVATE
    ${PROJECT_SOURCE_DIR}/server/src/service ${PROJECT_SOURCE_DIR}/server/src/network)
# Plugins the scene tests load (ScenePluginTest, the server tests).
add_dependencies(marion-scene-tests marion-scenes marion-test-plugins)
add_dependencies(marion-scenes-tests marion-scenes)
add_dependencies(marion-server-tests marion-scenes)

# Real cells from ../shared/data (skipped, saying so, without it): whole
# cell06 and the 30-cell label field through processCell, OME-Zarr copies of
# cell06. Minutes under the sanitizers' Debug builds (cell06's mitochondria
# alone take 130 s under ASan), so the sanitizer presets leave the label
# out, and do not build it (MARION_REALDATA_TESTS OFF); the synthetic unit
# tests run the same code there.
option(MARION_REALDATA_TESTS "Build marion-realdata-tests (tests/realdata)" ON)
if(MARION_REALDATA_TESTS)
    file(GLOB marion_realdata_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/realdata/*.cpp)
    # Three files with helpers of the same names: no unity batch to gain.
    set_source_files_properties(${marion_realdata_sources} PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
    marion_test(marion-realdata-tests LABELS realdata GL_LABELS realdata
        SOURCES ${marion_realdata_sources} LIBRARIES marion_cell_render)
    add_dependencies(marion-realdata-tests marion-scenes)
endif()

file(GLOB marion_golden_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/golden/*.cpp)
marion_test(marion-golden-tests GL_LABELS "gl;golden" SOURCES ${marion_golden_sources} LIBRARIES marion_cell_render)

marion_test(marion-render-cli-tests
    SOURCES cli/RenderCliGLTest.cpp SLOW "^RenderCliGLTest\\.RendersEveryFrameOfAStory$")
target_compile_definitions(marion-render-cli-tests PRIVATE
    MARION_RENDER_EXE="$<TARGET_FILE:marion-render>"
    MARION_DATA_EXE="$<TARGET_FILE:marion-data>")

marion_test(marion-server-cli-tests LABELS "server;memory"
    SOURCES cli/ServerCliTest.cpp)
target_compile_definitions(marion-server-cli-tests PRIVATE
    MARION_SERVER_EXE="$<TARGET_FILE:marion-server>")

# Formatting is part of the suite: .clang-format is checked, not suggested.
# clang-format 14 (Debian 12) does not know InsertBraces yet; it warns about
# the key and formats everything else (braces are checked by clang-tidy).
find_program(MARION_CLANG_FORMAT NAMES clang-format clang-format-14)
if(MARION_CLANG_FORMAT)
    file(GLOB_RECURSE marion_format_files CONFIGURE_DEPENDS
        ${PROJECT_SOURCE_DIR}/pipeline/*.h ${PROJECT_SOURCE_DIR}/pipeline/*.cpp
        ${PROJECT_SOURCE_DIR}/balancer/*.h ${PROJECT_SOURCE_DIR}/balancer/*.cpp
        ${PROJECT_SOURCE_DIR}/server/*.h ${PROJECT_SOURCE_DIR}/server/*.cpp
        ${PROJECT_SOURCE_DIR}/tools/*.h ${PROJECT_SOURCE_DIR}/tools/*.cpp
        ${PROJECT_SOURCE_DIR}/scenes/*.h ${PROJECT_SOURCE_DIR}/scenes/*.cpp
        ${PROJECT_SOURCE_DIR}/bench/*.h ${PROJECT_SOURCE_DIR}/bench/*.cpp
        ${PROJECT_SOURCE_DIR}/tests/*.h ${PROJECT_SOURCE_DIR}/tests/*.cpp)
    # npm packages (bench/server/artillery, tests/browser) bring C headers.
    list(FILTER marion_format_files EXCLUDE REGEX "/node_modules/")
    add_test(NAME format.clang-format
        COMMAND ${MARION_CLANG_FORMAT} --Wno-error=unknown --dry-run -Werror ${marion_format_files}
        WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(format.clang-format PROPERTIES LABELS unit)
endif()

# The manifest's JSON Schema agrees with the fixtures that ManifestTest feeds
# the C++ parser (Debian's python3 with python3-jsonschema).
find_program(MARION_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(MARION_SYSTEM_PYTHON)
    add_test(NAME schema.manifest
        COMMAND ${MARION_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/schema/check_manifest_schema.py
                ${PROJECT_SOURCE_DIR})
    set_tests_properties(schema.manifest PROPERTIES LABELS unit)

    # The folders' layout on the #include lines (tests/layout/check_layout.py):
    # no include from a lower stage to a higher one or into another's src/,
    # no include cycle; the self-test shows that each rule catches a bad tree.
    add_test(NAME layout.includes
        COMMAND ${MARION_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/layout/check_layout.py
                ${PROJECT_SOURCE_DIR})
    add_test(NAME layout.self-test
        COMMAND ${MARION_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/layout/check_layout.py --self-test)
    set_tests_properties(layout.includes layout.self-test PROPERTIES LABELS unit)
endif()

# The server over loopback with a real WebSocket client (Python), label server.
add_subdirectory(server)
# The web client in headless Chromium against a real server, label browser.
add_subdirectory(browser)
# The deployment files checked offline (Dockerfile, Kubernetes, compose, scripts), label unit.
add_subdirectory(deploy)
add_subdirectory(fuzz)
