# libFuzzer targets, label fuzz (README.md here): the WebSocket request parser
# and every file loader. Each runs for a bounded time over a scratch corpus
# seeded from corpus/<target>/, and a regression test runs every committed
# corpus file once, so an input that crashed once stays fixed.
#
# The code under test is compiled again here with coverage instrumentation
# (-fsanitize=fuzzer-no-link) into targets of this folder, so libFuzzer sees
# the branches of the loaders and the parser, while marion::pipeline and
# marion::server keep their own flags (and no fuzz target waits for them).

if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang" AND MARION_SANITIZE STREQUAL "address")
    set(marion_fuzz_default ON)
else()
    set(marion_fuzz_default OFF)
endif()
option(MARION_FUZZ "Build the libFuzzer targets (needs clang; on by default with MARION_SANITIZE=address)"
    ${marion_fuzz_default})
if(NOT MARION_FUZZ)
    return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "MARION_FUZZ needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}")
endif()

set(MARION_FUZZ_SECONDS 5 CACHE STRING "Seconds each fuzz.<target> test fuzzes for")
set(MARION_FUZZ_RSS_MB 2048 CACHE STRING "libFuzzer's -rss_limit_mb in the fuzz tests")

# The loaders and what they use, coverage-instrumented.
set(marion_fuzz_loader_sources
    core/src/Error.cpp
    core/src/FileIo.cpp
    data/src/FibreFile.cpp
    data/src/FibreSet.cpp
    data/src/GeometryParsing.cpp
    data/src/Manifest.cpp
    data/src/Mesh.cpp
    data/src/MeshFile.cpp
    data/src/ObjReader.cpp
    data/src/OmeXml.cpp
    data/src/PlyReader.cpp
    data/src/SliceFolder.cpp
    data/src/SwcReader.cpp
    data/src/TiffReader.cpp
    data/src/Volume.cpp
    data/src/VolumeFile.cpp
    data/src/VtkReader.cpp
    data/src/ZarrCodecs.cpp
    data/src/ZarrReader.cpp)
list(TRANSFORM marion_fuzz_loader_sources PREPEND ${PROJECT_SOURCE_DIR}/pipeline/)
add_library(marion_fuzz_loaders STATIC ${marion_fuzz_loader_sources})
target_include_directories(marion_fuzz_loaders
    PUBLIC $<TARGET_PROPERTY:marion_core,INTERFACE_INCLUDE_DIRECTORIES>
           $<TARGET_PROPERTY:marion_pipeline,INTERFACE_INCLUDE_DIRECTORIES>)
target_compile_definitions(marion_fuzz_loaders
    PUBLIC $<TARGET_PROPERTY:marion_pipeline,INTERFACE_COMPILE_DEFINITIONS>)
target_link_libraries(marion_fuzz_loaders
    PUBLIC glm::glm
    PRIVATE TIFF::TIFF PNG::PNG pugixml::pugixml nlohmann_json::nlohmann_json spdlog::spdlog
            PkgConfig::Blosc PkgConfig::Zstd ZLIB::ZLIB Threads::Threads)
marion_target_settings(marion_fuzz_loaders)
target_compile_options(marion_fuzz_loaders PRIVATE -fsanitize=fuzzer-no-link)
# In batches as in pipeline/ (the same file compiles on its own there, for
# the same reason): 19 files' shared headers parsed a few times, not 19.
marion_unity_build(marion_fuzz_loaders)
set_source_files_properties(${PROJECT_SOURCE_DIR}/pipeline/data/src/Manifest.cpp
    TARGET_DIRECTORY marion_fuzz_loaders PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

# marion_fuzzer(NAME SOURCES <files> LIBRARIES <targets> [DICT <file>])
# Builds marion-fuzz-NAME and registers fuzz.NAME and fuzz.NAME.corpus.
function(marion_fuzzer name)
    cmake_parse_arguments(ARG "" "DICT" "SOURCES;LIBRARIES" ${ARGN})
    set(target marion-fuzz-${name})
    add_executable(${target} ${ARG_SOURCES})
    target_link_libraries(${target} PRIVATE ${ARG_LIBRARIES} spdlog::spdlog)
    marion_target_settings(${target})
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)

    set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set(dict "")
    if(ARG_DICT)
        set(dict ${CMAKE_CURRENT_SOURCE_DIR}/${ARG_DICT})
    endif()
    # The sanitizer options of the asan test preset, so plain ctest runs alike.
    set(environment
        "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:intercept_tls_get_addr=0"
        "LSAN_OPTIONS=suppressions=${PROJECT_SOURCE_DIR}/tests/sanitizers/lsan.supp:print_suppressions=0"
        "UBSAN_OPTIONS=print_stacktrace=1")
    set(run ${CMAKE_COMMAND} -DFUZZER=$<TARGET_FILE:${target}> -DCORPUS=${corpus}
        -DWORK=${CMAKE_CURRENT_BINARY_DIR}/work/${name} -DDICT=${dict})
    add_test(NAME fuzz.${name}
        COMMAND ${run} -DMODE=fuzz -DSECONDS=${MARION_FUZZ_SECONDS} -DRSS_MB=${MARION_FUZZ_RSS_MB}
                -P ${CMAKE_CURRENT_SOURCE_DIR}/RunFuzzer.cmake)
    add_test(NAME fuzz.${name}.corpus
        COMMAND ${run} -DMODE=corpus -DRSS_MB=${MARION_FUZZ_RSS_MB}
                -P ${CMAKE_CURRENT_SOURCE_DIR}/RunFuzzer.cmake)
    math(EXPR timeout "${MARION_FUZZ_SECONDS} + 120")
    # Each fuzzes for SECONDS on one core: started before the short tests, so
    # none is left running alone at the end of ctest -j.
    set_tests_properties(fuzz.${name} PROPERTIES
        LABELS fuzz ENVIRONMENT "${environment}" TIMEOUT ${timeout} COST ${MARION_FUZZ_SECONDS})
    set_tests_properties(fuzz.${name}.corpus PROPERTIES
        LABELS fuzz ENVIRONMENT "${environment}" TIMEOUT 300)
endfunction()

# The request parser and what it calls (parameters, camera, quality presets),
# instrumented here; the rest comes from marion_fuzz_loaders.
marion_fuzzer(request DICT request.dict
    SOURCES FuzzRequest.cpp
            ${PROJECT_SOURCE_DIR}/server/src/service/Protocol.cpp
            ${PROJECT_SOURCE_DIR}/pipeline/scene/src/Parameters.cpp
            ${PROJECT_SOURCE_DIR}/pipeline/scene/src/QualityPreset.cpp
            ${PROJECT_SOURCE_DIR}/pipeline/render/src/Camera.cpp
    LIBRARIES marion_fuzz_loaders nlohmann_json::nlohmann_json)
target_include_directories(marion-fuzz-request PRIVATE ${PROJECT_SOURCE_DIR}/server/src/service)

marion_fuzzer(tiff DICT tiff.dict SOURCES FuzzTiff.cpp LIBRARIES marion_fuzz_loaders)
marion_fuzzer(obj DICT obj.dict SOURCES FuzzObj.cpp LIBRARIES marion_fuzz_loaders)
marion_fuzzer(ply DICT ply.dict SOURCES FuzzPly.cpp LIBRARIES marion_fuzz_loaders)
marion_fuzzer(vtk DICT vtk.dict SOURCES FuzzVtk.cpp LIBRARIES marion_fuzz_loaders)
marion_fuzzer(swc DICT swc.dict SOURCES FuzzSwc.cpp LIBRARIES marion_fuzz_loaders)
marion_fuzzer(manifest DICT manifest.dict SOURCES FuzzManifest.cpp LIBRARIES marion_fuzz_loaders)
marion_fuzzer(zarr DICT zarr.dict SOURCES FuzzZarr.cpp LIBRARIES marion_fuzz_loaders)

add_custom_target(marion-fuzzers DEPENDS
    marion-fuzz-request marion-fuzz-tiff marion-fuzz-obj marion-fuzz-ply marion-fuzz-vtk
    marion-fuzz-swc marion-fuzz-manifest marion-fuzz-zarr)
