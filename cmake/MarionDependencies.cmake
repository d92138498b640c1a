# Every dependency comes from a Debian 12 package (deploy/install-deps.sh installs
# them); nothing is downloaded at configure or build time.

# OpenGL and EGL through glvnd: libOpenGL.so.0 exports every GL 4.5 core entry
# point as a per-thread dispatch stub, so no function loader is needed (see
# docs/ARCHITECTURE.md, "Why no libepoxy").
set(OpenGL_GL_PREFERENCE GLVND)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)

find_package(glm REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(spdlog 1.10 REQUIRED)
find_package(TIFF REQUIRED)
find_package(PNG REQUIRED)
find_package(Threads REQUIRED)

# OME-XML metadata inside OME-TIFF files (namespaces, attributes).
find_package(pugixml 1.11 REQUIRED)

find_package(PkgConfig REQUIRED)
pkg_check_modules(TurboJPEG REQUIRED IMPORTED_TARGET libturbojpeg>=2.0)
# Content hashes and checksums of the processed-data cache (XXH3, ~10 GB/s).
pkg_check_modules(XXHash REQUIRED IMPORTED_TARGET libxxhash>=0.8)
# OME-Zarr chunks (pipeline/data/src/ZarrCodecs.cpp): Debian packages no
# C++ Zarr library, so the reader is written on the codecs' own libraries.
pkg_check_modules(Blosc REQUIRED IMPORTED_TARGET blosc>=1.14)
pkg_check_modules(Zstd REQUIRED IMPORTED_TARGET libzstd>=1.4)
find_package(ZLIB REQUIRED)
# SHA-256 of a guided tour's key (its id), from OpenSSL's libcrypto.
find_package(OpenSSL 3.0 REQUIRED COMPONENTS Crypto)
# H.264 frames (pipeline/codec/src/VideoCodec.cpp): libavcodec's libx264 and
# h264_nvenc encoders and its decoder (RGB to YUV is Marion's own:
# pipeline/codec/src/YuvConversion.h says why not libswscale).
pkg_check_modules(LibAV REQUIRED IMPORTED_TARGET libavcodec>=59 libavutil>=57)
# The GPU order of processed surfaces (vertex cache, vertex fetch).
find_package(meshoptimizer 0.18 REQUIRED)

if(MARION_BUILD_TESTS)
    find_package(GTest REQUIRED)
    # libjpeg-turbo's libjpeg API: its own restart-interval encoder is what
    # JpegStripTest checks the server's strip joining against, byte for byte.
    find_package(JPEG REQUIRED)
endif()
if(MARION_BUILD_BENCH)
    find_package(benchmark REQUIRED)
    # bench/mesh-study compares Marion's OBJ reader and simplification with
    # tinyobjloader and meshoptimizer (both ship CMake config files).
    find_package(tinyobjloader REQUIRED) # its config says version "2rc10"
endif()
