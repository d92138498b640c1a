#!/usr/bin/env bash
# Installs everything Marion needs to build, run and test, from Debian 12
# packages. Idempotent: when every package is present it only checks.
set -euo pipefail

packages=(
    # build tools
    cmake ninja-build pkg-config g++ clang clang-format lld
    # OpenGL and EGL through glvnd; Mesa's llvmpipe is the software device
    libegl-dev libgl-dev libopengl-dev libegl-mesa0 libgl1-mesa-dri
    # libraries
    libglm-dev libboost-dev libboost-program-options-dev libturbojpeg0-dev
    nlohmann-json3-dev libspdlog-dev libtiff-dev libpng-dev libpugixml-dev libxxhash-dev
    # H.264 frames: libavcodec (libx264, h264_nvenc)
    libavcodec-dev
    # OME-Zarr chunks: blosc, zstd, zlib/gzip (no C++ Zarr library is packaged)
    libblosc-dev libzstd-dev zlib1g-dev
    # the GPU order of processed surfaces (vertex cache, vertex fetch)
    libmeshoptimizer-dev
    # SHA-256 of a guided tour's key (OpenSSL's libcrypto)
    libssl-dev
    # tests and benchmarks (the sanitizer runtimes come with clang); libjpeg's
    # own API is the reference encoder JpegStripTest checks strips against
    libgtest-dev libgmock-dev libbenchmark-dev libjpeg62-turbo-dev
    # bench/mesh-study measures Marion's OBJ reader against it
    libtinyobjloader-dev
    # Debian's python3 cross-checks the manifest's JSON Schema and drives the
    # server tests (a real WebSocket client; JPEGs decoded with Pillow)
    python3 python3-jsonschema python3-websockets python3-pil python3-numpy
    # the H.264 frames decoded in the server tests (PyAV, on Debian's FFmpeg)
    python3-av
    # Zarr v2 test images (zarr 2.13) and the codecs of tests/data/zarr/write_zarr.py
    python3-zarr python3-numcodecs
    # the web client's tests: Debian's Chromium, driven by npm's playwright-core
    chromium nodejs
    # marion-render --story makes an MP4 of the frames with it
    ffmpeg
    # deploy/: nginx in front of several instances (tested on loopback), and
    # the offline checks of the shipped YAML and shell scripts
    nginx-light yamllint shellcheck
    # deploy/prometheus: promtool checks it, and Prometheus scrapes servers on
    # loopback in a test, on a port of its own (the package's service, where
    # an init system starts it, keeps 9090); PyYAML writes its configuration
    prometheus python3-yaml
)
# npm comes with Debian's npm package, or inside another nodejs build (such
# as NodeSource's), which Debian's npm would conflict with.
if ! command -v npm >/dev/null; then
    packages+=(npm)
fi
# `install-deps.sh --bench` adds what the benchmark studies use: the quality
# study's plots and the VTK reference renderer (X11 only, hence Xvfb).
if [[ ${1:-} == --bench ]]; then
    packages+=(python3-matplotlib python3-numpy python3-vtk9 xvfb libjpeg-turbo-progs)
elif [[ $# -gt 0 ]]; then
    echo "install-deps: unknown argument '$1' (use --bench or nothing)" >&2
    exit 2
fi

missing=()
for package in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$package")
    fi
done
if ((${#missing[@]} == 0)); then
    echo "install-deps: all ${#packages[@]} packages are installed"
    exit 0
fi

sudo=()
if [[ $(id -u) -ne 0 ]]; then
    if ! command -v sudo >/dev/null; then
        echo "install-deps: root (or sudo) is needed to install: ${missing[*]}" >&2
        exit 1
    fi
    sudo=(sudo)
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
"${sudo[@]}" apt-get update -q
"${sudo[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
