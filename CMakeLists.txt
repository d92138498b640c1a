cmake_minimum_required(VERSION 3.25)
project(Marion
    VERSION 0.1.0
    DESCRIPTION "Headless remote rendering of illustrated cell biology"
    LANGUAGES CXX)

# Options: each one changes what is built, never how a target's own flags read.
option(MARION_STRICT "Build with warnings as errors (per target)" OFF)
option(MARION_BUILD_TESTS "Build the GoogleTest suites" ON)
option(MARION_BUILD_BENCH "Build the Google Benchmark programs in bench/" ON)
# Unity builds of the test programs and the server library: their files share
# heavy headers (GoogleTest, Boost.Beast, nlohmann/json) and the same template
# instances, which a unity batch parses and compiles once instead of per file.
# The presets turn it on; it changes how fast a clean build is, not its flags.
option(MARION_UNITY_BUILD "Unity-build the test programs and the server library" OFF)
set(MARION_SANITIZE "" CACHE STRING "Sanitizers for Marion's targets: '', 'address', 'thread'")
set_property(CACHE MARION_SANITIZE PROPERTY STRINGS "" address thread)
# The test programs' optimisation level (-O0, -O1...; empty: the build
# type's). They drive the libraries, which keep theirs; most of their own
# code is GoogleTest's and Boost.Beast's templates, quick to run and slow to
# optimise (a server-test batch under ASan: 74 s to compile at -O1, 25 s at
# -O0). The presets set it; it never touches what ships.
set(MARION_TEST_OPTIMIZATION "" CACHE STRING "Optimisation flag of the test programs (empty: the build type's)")
# The same for the server's libraries and programs and the command-line
# tools: code that drives the pipeline and waits on sockets, the GPU and the
# codecs, with no loop over pixels or voxels of its own, and most of it
# Boost.Beast's and Asio's templates (the server library under ASan: 143 s
# to compile at -O1, 52 s at -O0). The asan preset sets -O0: its build is
# what the CI run's last tier waits for, and it saves 130 s of CPU there
# where its server tests take 61 s more (179 -> 240 s). The tsan preset keeps
# -O1: its build is done before its tests start, and those tests are the
# run's longest chain.
set(MARION_SERVICE_OPTIMIZATION "" CACHE STRING
    "Optimisation flag of the server's libraries and the command-line tools (empty: the build type's)")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Installed programs find libmarion-pipeline beside them (<prefix>/lib), with
# no ldconfig or LD_LIBRARY_PATH.
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

# lld links the test and sanitizer programs three to four times faster than
# ld.bfd (deploy/install-deps.sh installs it); without it the default links.
include(CheckLinkerFlag)
check_linker_flag(CXX "-fuse-ld=lld" MARION_HAVE_LLD)
if(MARION_HAVE_LLD)
    add_link_options(-fuse-ld=lld)
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(MarionDependencies)
include(MarionTargets)

# Where the GLSL sources live when running from the build tree; installed
# builds and containers override it with --shader-dir or MARION_SHADER_DIR.
set(MARION_SOURCE_SHADER_DIR "${CMAKE_CURRENT_SOURCE_DIR}/shaders")

add_subdirectory(balancer)
add_subdirectory(pipeline)
add_subdirectory(scenes)
add_subdirectory(server)
add_subdirectory(tools)

if(MARION_BUILD_TESTS)
    enable_testing()
    add_subdirectory(tests)
endif()
if(MARION_BUILD_BENCH)
    add_subdirectory(bench)
endif()

include(GNUInstallDirs)
install(DIRECTORY shaders/ DESTINATION ${CMAKE_INSTALL_DATADIR}/marion/shaders)
