# marion-server in a container (docs/operations.md). The build context is the
# repository root:
#
#   docker build -f deploy/Dockerfile -t marion-server .
#   docker run --rm --gpus all --stop-timeout 45 -p 8080:8080 marion-server
#
# Two stages: the release preset built on debian:12 with the -dev packages of
# deploy/install-deps.sh (tests/deploy checks that none is missing here), then
# debian:12-slim with only the shared libraries the installed programs link
# (tests/deploy compares them with the build tree's binaries). The same image
# renders on NVIDIA GPUs (the NVIDIA container toolkit injects the driver; the
# EGL vendor file below makes glvnd load it) and, without a GPU, on Mesa's
# llvmpipe.

FROM debian:12 AS build

ARG DEBIAN_FRONTEND=noninteractive
# The build half of deploy/install-deps.sh: compiler, CMake, and the -dev
# package of every library Marion finds with find_package or pkg-config. The
# tests and benchmarks are not built, so GoogleTest, Google Benchmark, Python
# and Chromium are not needed.
RUN apt-get update -q \
    && apt-get install -y -q --no-install-recommends \
        cmake ninja-build pkg-config g++ \
        libegl-dev libgl-dev libopengl-dev \
        libglm-dev libboost-dev libboost-program-options-dev libturbojpeg0-dev \
        nlohmann-json3-dev libspdlog-dev libtiff-dev libpng-dev libpugixml-dev libxxhash-dev \
        libblosc-dev libzstd-dev zlib1g-dev libmeshoptimizer-dev libssl-dev \
        libavcodec-dev \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /src
# Only what the release build reads, so an edit to docs/ or tests/ keeps the
# build layer cached (tests/deploy checks every add_subdirectory of the top
# CMakeLists.txt that the build turns on is copied).
COPY CMakeLists.txt CMakePresets.json ./
COPY cmake/ cmake/
COPY balancer/ balancer/
COPY pipeline/ pipeline/
COPY scenes/ scenes/
COPY server/ server/
COPY shaders/ shaders/
COPY tools/ tools/
COPY web-client/ web-client/
# cmake --install puts the programs in bin/ (RUNPATH $ORIGIN/../lib),
# libmarion-core and libmarion-pipeline in lib/, the scene plugins in
# lib/marion/scenes/, the GLSL sources in share/marion/shaders/ and the web
# client in share/marion/web-client/, where the programs look for them next
# to themselves.
RUN cmake --preset release -DMARION_BUILD_TESTS=OFF -DMARION_BUILD_BENCH=OFF \
    && cmake --build --preset release \
    && cmake --install build/release --prefix /opt/marion --strip

FROM debian:12-slim

ARG DEBIAN_FRONTEND=noninteractive
# Runtime libraries, one package per shared library the programs and the
# scene plugins link (their own dependencies come with them): glvnd's EGL and
# OpenGL dispatch, Mesa's EGL vendor and DRI drivers (llvmpipe when there is no
# GPU), and the libraries of deploy/install-deps.sh. curl is for the health
# check (deploy/healthcheck.sh), ffmpeg for the render jobs' MP4 encoding
# (/api/render-jobs pipes JPEG frames into it; docs/stories.md).
RUN apt-get update -q \
    && apt-get install -y -q --no-install-recommends \
        libegl1 libopengl0 libglvnd0 libegl-mesa0 libgl1-mesa-dri \
        libboost-program-options1.74.0 libfmt9 libspdlog1.10 libturbojpeg0 \
        libtiff6 libpng16-16 libpugixml1v5 libxxhash0 libblosc1 libzstd1 zlib1g \
        libmeshoptimizer2d libssl3 libavcodec59 libavutil57 curl ffmpeg \
    && rm -rf /var/lib/apt/lists/*

# glvnd loads the EGL vendors named in egl_vendor.d; the NVIDIA container
# toolkit injects libEGL_nvidia.so.0 but not always this file, and without it
# EGL lists only Mesa's devices (the server then warns, loudly, that a GPU was
# requested but only a software rasteriser was found).
RUN mkdir -p /usr/share/glvnd/egl_vendor.d \
    && printf '%s\n' '{"file_format_version": "1.0.0", "ICD": {"library_path": "libEGL_nvidia.so.0"}}' \
        > /usr/share/glvnd/egl_vendor.d/10_nvidia.json

COPY --from=build /opt/marion /opt/marion
COPY deploy/healthcheck.sh /opt/marion/bin/marion-healthcheck

# The user owns its home and the processed-data cache (which also keeps the
# cost tables and the drivers' shader caches across restarts).
RUN groupadd --system --gid 10001 marion \
    && useradd --system --uid 10001 --gid marion --home-dir /var/lib/marion --create-home \
        --shell /usr/sbin/nologin marion \
    && mkdir -p /var/cache/marion \
    && chown marion:marion /var/cache/marion

# The driver capabilities the container toolkit injects: graphics brings the
# EGL and OpenGL libraries, utility nvidia-smi. NVIDIA_VISIBLE_DEVICES=all is
# what docker --gpus, compose device reservations and the Kubernetes device
# plugin narrow down.
ENV PATH=/opt/marion/bin:$PATH \
    MARION_HOST=0.0.0.0 \
    MARION_PORT=8080 \
    MARION_PORT_FILE=/tmp/marion-server.port \
    NVIDIA_VISIBLE_DEVICES=all \
    NVIDIA_DRIVER_CAPABILITIES=graphics,utility \
    MARION_SHADER_DIR=/opt/marion/share/marion/shaders \
    MARION_SCENE_DIR=/opt/marion/lib/marion/scenes \
    MARION_CACHE_DIR=/var/cache/marion \
    MARION_LOG_LEVEL=info \
    MESA_SHADER_CACHE_DIR=/var/cache/marion/gl-mesa \
    __GL_SHADER_DISK_CACHE_PATH=/var/cache/marion/gl-nvidia

LABEL org.opencontainers.image.title="marion-server" \
      org.opencontainers.image.description="Remote rendering of illustrated cells over WebSocket"

VOLUME ["/var/cache/marion"]
USER 10001:10001
WORKDIR /var/lib/marion
EXPOSE 8080

# /healthz answers as soon as the port is open (the data load comes after);
# /readyz is the readiness check of docs/operations.md. marion-healthcheck
# (deploy/healthcheck.sh) asks 127.0.0.1 on the port marion-server wrote to
# MARION_PORT_FILE once bound, so the check follows --port and MARION_PORT
# (/tmp is writable, an emptyDir under deploy/k8s's read-only root). No
# --start-period: three failures 10 s apart already outlast the start-up
# before the port opens (and dockerfilelint 1.8 misreads the option).
HEALTHCHECK --interval=10s --timeout=3s --retries=3 CMD ["/opt/marion/bin/marion-healthcheck"]

# SIGTERM: stop accepting, finish the queued renders within --drain-timeout
# (30 s), close the WebSockets with 1001, exit 0. docker stop waits 10 s by
# default: run with --stop-timeout 45 (compose: stop_grace_period).
STOPSIGNAL SIGTERM
# Listening on MARION_HOST:MARION_PORT (above); any marion-server option can
# follow the image name (docker run ... marion-server --workers 4).
ENTRYPOINT ["/opt/marion/bin/marion-server"]
