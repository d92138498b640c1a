#!/usr/bin/env bash
# The container image built, run and stopped with podman, as an operator
# would (docs/operations.md, "The image check"):
#
#   tests/deploy/image_check.sh                        deploy/Dockerfile as it is (compiles, ~6 min)
#   tests/deploy/image_check.sh --prebuilt build/release
#                                                      the runtime stage only, /opt/marion from
#                                                      `cmake --install` of that build tree
#
# 1. Base images: debian:12 and debian:12-slim (docker.io/library/, which
#    `FROM debian:12` resolves to) made with debootstrap --variant=minbase
#    bookworm and podman import when absent, since no registry may be
#    reachable. Kept at the end unless --remove-base-images (which removes
#    only those this run made).
# 2. The image: `podman build --format docker` (the OCI format would drop the
#    HEALTHCHECK). --prebuilt builds deploy/Dockerfile's last stage with its
#    `COPY --from=build /opt/marion` taking the install tree instead.
# 3. A container without a GPU and with `--port`: /readyz turns 200, a frame
#    comes over /ws as a JPEG of the size asked, `podman healthcheck run`
#    passes, the server runs as uid 10001. A second one with `-e
#    MARION_PORT`: its health check passes too, and fails when pointed at no
#    port file.
# 4. A story saved through /api/views and /api/stories and rendered to an
#    MP4 by a render job (the image's ffmpeg); then `podman stop` with a WebSocket open: closed with 1001, exit code 0, the
#    drain in the log.
# 5. The containers and the image are removed (also on failure).
#
# Run as root (rootless podman is allowed but untried). On hosts where
# crun refuses the cgroup layout, or where podman's default ulimits exceed
# what the host allows, the temporary containers.conf below (CONTAINERS_CONF)
# picks runc and the host's hard limits; /etc is never edited. The build's
# apt-get runs with --network host.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
PREBUILT=""
REMOVE_BASE=0
KEEP_IMAGE=0
BASE_ONLY=0
HOST_NETWORK=0
MIRROR=${MARION_DEBIAN_MIRROR:-http://deb.debian.org/debian}
BASE_FULL=docker.io/library/debian:12
BASE_SLIM=docker.io/library/debian:12-slim
UID_EXPECTED=10001

usage() {
    sed -n '2,9p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
    cat <<EOF
Options:
  --prebuilt DIR          build only the runtime stage, with cmake --install DIR
  --remove-base-images    remove the base images at the end, if this run made them
                          (default: kept, so the next run skips debootstrap)
  --keep-image            keep the image (localhost/marion-image-check:PID) at the end
  --base-images-only      make the base images when absent, and stop there
  --host-network          run the containers with --network host (default: podman's
                          bridge, with --publish 127.0.0.1:FREE:9000)
Environment: MARION_DEBIAN_MIRROR (default http://deb.debian.org/debian) for debootstrap
and the base images' apt sources.
EOF
}

while [[ $# -gt 0 ]]; do
    case $1 in
        --prebuilt)
            [[ $# -ge 2 ]] || { echo "image_check: --prebuilt needs a build folder" >&2; exit 2; }
            PREBUILT=$2
            shift 2
            ;;
        --remove-base-images) REMOVE_BASE=1; shift ;;
        --keep-image) KEEP_IMAGE=1; shift ;;
        --base-images-only) BASE_ONLY=1; shift ;;
        --host-network) HOST_NETWORK=1; shift ;;
        -h | --help) usage; exit 0 ;;
        *) echo "image_check: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
done

START=$(date +%s)
log() { printf '[image_check %4ds] %s\n' "$(($(date +%s) - START))" "$*"; }
die() { printf 'image_check: FAILED: %s\n' "$*" >&2; exit 1; }

# --- prerequisites, each with what to do about it -------------------------
command -v podman >/dev/null ||
    die "podman is missing (Debian: apt-get install podman runc uidmap fuse-overlayfs slirp4netns)"
command -v runc >/dev/null || die "runc is missing (Debian: apt-get install runc)"
command -v curl >/dev/null || die "curl is missing (Debian: apt-get install curl)"
if ! /usr/bin/python3 -c 'import websockets, jsonschema, numpy, PIL' 2>/dev/null; then
    die "/usr/bin/python3 with websockets, jsonschema, numpy and PIL is missing" \
        "(Debian: apt-get install python3-websockets python3-jsonschema python3-numpy python3-pil)"
fi
if [[ $EUID -ne 0 ]]; then
    podman unshare true 2>/dev/null ||
        die "not root, and rootless podman cannot make a user namespace (needs uidmap and" \
            "entries for $(id -un) in /etc/subuid and /etc/subgid); run as root"
fi
if [[ -n $PREBUILT ]]; then
    [[ -f $PREBUILT/cmake_install.cmake ]] ||
        die "--prebuilt $PREBUILT: not a configured build tree (no cmake_install.cmake)"
    [[ -x $PREBUILT/server/marion-server ]] ||
        die "--prebuilt $PREBUILT: no server/marion-server; build it first (cmake --build)"
fi

TAG=$$
IMAGE=localhost/marion-image-check:$TAG
BY_OPTION=marion-image-check-$TAG-port
BY_ENV=marion-image-check-$TAG-env
MADE_BASE=()
WORK=""

# One name per call: podman 4.3's rm -f removes nothing when one of several
# names is missing. --volumes: the anonymous volume of the image's VOLUME.
remove_container() {
    podman rm --force --ignore --volumes --time 0 "$1" >/dev/null 2>&1
}

cleanup() {
    local status=$?
    set +e
    if [[ $status -ne 0 ]]; then
        for name in "$BY_OPTION" "$BY_ENV"; do
            if podman container exists "$name" 2>/dev/null; then
                echo "--- podman logs $name (last 40 lines) ---" >&2
                podman logs "$name" 2>&1 | tail -n 40 >&2
            fi
        done
    fi
    remove_container "$BY_OPTION"
    remove_container "$BY_ENV"
    if [[ $KEEP_IMAGE -eq 0 ]]; then
        podman rmi -f "$IMAGE" >/dev/null 2>&1
    fi
    if [[ $REMOVE_BASE -eq 1 && ${#MADE_BASE[@]} -gt 0 ]]; then
        podman rmi "${MADE_BASE[@]}" >/dev/null 2>&1
    fi
    [[ -n $WORK ]] && rm -rf "$WORK"
    if [[ $status -eq 0 ]]; then
        log "passed"
    fi
}
trap cleanup EXIT
WORK=$(mktemp -d "${TMPDIR:-/var/tmp}/marion-image-check.XXXXXX")

# runc, and ulimits the host allows (podman's defaults, nofile 1048576, fail
# where the hard limit is lower; nproc at most 32768).
nofile=$(ulimit -Hn)
nproc=$(ulimit -Hu)
[[ $nofile == unlimited || $nofile -gt 1048576 ]] && nofile=1048576
[[ $nproc == unlimited || $nproc -gt 32768 ]] && nproc=32768
cat >"$WORK/containers.conf" <<EOF
[containers]
default_ulimits = ["nofile=$nofile:$nofile", "nproc=$nproc:$nproc"]

[engine]
runtime = "runc"
EOF
export CONTAINERS_CONF=$WORK/containers.conf

# --- 1. base images ---------------------------------------------------------
make_base_images() {
    command -v debootstrap >/dev/null ||
        die "the base images are absent and debootstrap is missing (Debian: apt-get install debootstrap)"
    [[ $EUID -eq 0 ]] || die "the base images are absent, and debootstrap needs root"
    local rootfs=$WORK/rootfs security=${MIRROR%/debian}/debian-security
    log "making $BASE_FULL and $BASE_SLIM: debootstrap --variant=minbase bookworm $MIRROR"
    debootstrap --variant=minbase bookworm "$rootfs" "$MIRROR" >"$WORK/debootstrap.log" 2>&1 || {
        tail -n 20 "$WORK/debootstrap.log" >&2
        die "debootstrap failed (is $MIRROR reachable? MARION_DEBIAN_MIRROR names another)"
    }
    # The apt sources of Docker's debian:12: the release, its updates and
    # the security archive.
    rm -f "$rootfs/etc/apt/sources.list"
    cat >"$rootfs/etc/apt/sources.list.d/debian.sources" <<EOF
Types: deb
URIs: $MIRROR
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: $security
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
    rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/* "$rootfs"/tmp/*
    tar --numeric-owner -C "$rootfs" -c . |
        podman import --change 'CMD ["bash"]' - "$BASE_FULL" >"$WORK/import.log" 2>&1 ||
            die "podman import $BASE_FULL failed: $(tail -n 5 "$WORK/import.log")"
    MADE_BASE+=("$BASE_FULL")
    # debian:12-slim is the same system without documentation, manual pages
    # and translations, kept out of later installs by dpkg (as the official
    # image does).
    cat >"$rootfs/etc/dpkg/dpkg.cfg.d/docker-slim" <<'EOF'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/info/*
path-exclude /usr/share/locale/*
path-exclude /usr/share/lintian/*
EOF
    find "$rootfs/usr/share/doc" -mindepth 1 -not -name copyright -not -type d -delete
    rm -rf "$rootfs"/usr/share/man/* "$rootfs"/usr/share/info/* "$rootfs"/usr/share/locale/*
    tar --numeric-owner -C "$rootfs" -c . |
        podman import --change 'CMD ["bash"]' - "$BASE_SLIM" >"$WORK/import.log" 2>&1 ||
            die "podman import $BASE_SLIM failed: $(tail -n 5 "$WORK/import.log")"
    MADE_BASE+=("$BASE_SLIM")
    rm -rf "$rootfs"
}

t0=$(date +%s)
if podman image exists "$BASE_FULL" && podman image exists "$BASE_SLIM"; then
    log "base images present: $BASE_FULL, $BASE_SLIM"
    base_how=present
else
    make_base_images
    base_how="made in $(($(date +%s) - t0)) s"
    log "base images $base_how"
fi
if [[ $BASE_ONLY -eq 1 ]]; then
    exit 0
fi

# --- 2. the image -----------------------------------------------------------
t0=$(date +%s)
build=(nice -n 10 podman build --format docker --network host --pull=never --layers=false
       --tag "$IMAGE")
if [[ -z $PREBUILT ]]; then
    log "podman build --format docker -f deploy/Dockerfile (compiles the release preset)"
    "${build[@]}" -f "$ROOT/deploy/Dockerfile" "$ROOT" >"$WORK/build.log" 2>&1 || {
        tail -n 40 "$WORK/build.log" >&2
        die "podman build failed"
    }
    build_how=full
else
    context=$WORK/context
    mkdir -p "$context"
    log "cmake --install $PREBUILT --prefix <context>/opt-marion --strip"
    cmake --install "$PREBUILT" --prefix "$context/opt-marion" --strip >"$WORK/install.log" 2>&1 || {
        tail -n 20 "$WORK/install.log" >&2
        die "cmake --install $PREBUILT failed"
    }
    cp -r "$ROOT/deploy" "$context/deploy"
    # deploy/Dockerfile's last stage, the install prefix copied from the
    # context instead of the build stage.
    from_build='COPY --from=build /opt/marion /opt/marion'
    grep -qx "$from_build" "$ROOT/deploy/Dockerfile" ||
        die "deploy/Dockerfile has no line '$from_build' for --prebuilt to replace"
    awk -v last="$(grep -c '^FROM ' "$ROOT/deploy/Dockerfile")" \
        '/^FROM /{n++} n==last' "$ROOT/deploy/Dockerfile" |
        sed "s|^$from_build\$|COPY opt-marion/ /opt/marion/|" >"$WORK/Dockerfile.prebuilt"
    log "podman build --format docker of deploy/Dockerfile's runtime stage with the prebuilt tree"
    "${build[@]}" -f "$WORK/Dockerfile.prebuilt" "$context" >"$WORK/build.log" 2>&1 || {
        tail -n 40 "$WORK/build.log" >&2
        die "podman build failed"
    }
    build_how="prebuilt from $PREBUILT"
fi
build_seconds=$(($(date +%s) - t0))
log "image $IMAGE built in $build_seconds s ($build_how)"
health=$(podman image inspect --format '{{json .HealthCheck}}' "$IMAGE")
[[ $health == *marion-healthcheck* ]] ||
    die "the image has no HEALTHCHECK running marion-healthcheck: $health"

# --- 3. run it without a GPU ------------------------------------------------
free_port() {
    /usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}
running() {
    [[ $(podman inspect --format '{{.State.Running}}' "$1" 2>/dev/null) == true ]]
}
# Polls `$2...` every half second until it succeeds; fails after $1 seconds
# or when the container $CONTAINER stops.
wait_for() {
    local seconds=$1 deadline
    shift
    deadline=$(($(date +%s) + seconds))
    until "$@" >"$WORK/attempt.log" 2>&1; do
        running "$CONTAINER" || die "$CONTAINER exited ($(podman inspect --format \
            '{{.State.ExitCode}}' "$CONTAINER")) while waiting for: $*"
        [[ $(date +%s) -lt $deadline ]] ||
            die "$CONTAINER: not within $seconds s: $* ($(grep -v level= "$WORK/attempt.log"))"
        sleep 0.5
    done
}

# As an operator runs it: a port mapping to a container port other than
# the image's 8080, given by --port to one container and by MARION_PORT to
# the other. --host-network (for hosts where podman's bridge does not work)
# uses free ports of this host instead.
host_option=$(free_port)
host_env=$(free_port)
while [[ $host_env == "$host_option" ]]; do host_env=$(free_port); done
run=(podman run --detach --stop-timeout 45)
if [[ $HOST_NETWORK -eq 1 ]]; then
    port_option=$host_option
    port_env=$host_env
    run+=(--network host)
    publish_option=()
    publish_env=()
else
    port_option=9000
    port_env=9001
    publish_option=(--publish "127.0.0.1:$host_option:$port_option")
    publish_env=(--publish "127.0.0.1:$host_env:$port_env")
fi
t0=$(date +%s)
# podman's stderr to a file: without systemd it logs that it cannot start
# the health check's timer (podman healthcheck run below does not need one).
# The first one also lets an illustrator author into a presets folder (a
# tmpfs where an operator would mount a volume) and render a story to MP4.
AUTHOR_TOKEN=image-check-$$-$RANDOM
"${run[@]}" --name "$BY_OPTION" "${publish_option[@]}" \
    -e MARION_AUTHOR_TOKEN="$AUTHOR_TOKEN" --tmpfs /srv/presets:rw,mode=1777 \
    "$IMAGE" --port "$port_option" --presets /srv/presets \
    >/dev/null 2>"$WORK/run.log" || die "podman run failed: $(cat "$WORK/run.log")"
"${run[@]}" --name "$BY_ENV" "${publish_env[@]}" -e MARION_PORT="$port_env" "$IMAGE" \
    >/dev/null 2>"$WORK/run.log" || die "podman run failed: $(cat "$WORK/run.log")"
log "started $BY_OPTION (--port $port_option, on 127.0.0.1:$host_option) and" \
    "$BY_ENV (-e MARION_PORT=$port_env, on 127.0.0.1:$host_env)"

CONTAINER=$BY_ENV
wait_for 60 podman healthcheck run "$BY_ENV"
log "$BY_ENV: podman healthcheck run: healthy on MARION_PORT=$port_env"
if podman exec -e MARION_PORT_FILE=/tmp/no-such-file "$BY_ENV" /opt/marion/bin/marion-healthcheck \
    2>/dev/null; then
    die "the health check passed with no port file: it does not read the port the server bound"
fi
remove_container "$BY_ENV"

CONTAINER=$BY_OPTION
wait_for 600 curl --fail --silent --max-time 2 "http://127.0.0.1:$host_option/readyz"
ready_seconds=$(($(date +%s) - t0))
log "$BY_OPTION: /readyz 200 after $ready_seconds s"
podman healthcheck run "$BY_OPTION" >/dev/null ||
    die "$BY_OPTION: podman healthcheck run failed while /readyz answers 200 (--port $port_option)"
log "$BY_OPTION: podman healthcheck run: healthy on --port $port_option"
uids=$(podman exec "$BY_OPTION" awk '/^Uid:/ { print $2, $3, $4, $5 }' /proc/1/status)
[[ $uids == "$UID_EXPECTED $UID_EXPECTED $UID_EXPECTED $UID_EXPECTED" ]] ||
    die "marion-server runs as uids '$uids', not $UID_EXPECTED"
log "$BY_OPTION: marion-server (PID 1) runs as uid $UID_EXPECTED"

# --- 4. render, then stop with the WebSocket open -----------------------------
t0=$(date +%s)
/usr/bin/python3 "$ROOT/tests/deploy/image_check_client.py" --port "$host_option" \
    --width 320 --height 180 --author-token "$AUTHOR_TOKEN" \
    -- podman stop --time 45 "$BY_OPTION" ||
    die "the render job, the frame over /ws or the close with 1001 failed"
stop_seconds=$(($(date +%s) - t0))
exit_code=$(podman inspect --format '{{.State.ExitCode}}' "$BY_OPTION")
[[ $exit_code == 0 ]] || die "$BY_OPTION exited with $exit_code after podman stop, not 0"
podman logs "$BY_OPTION" >"$WORK/server.log" 2>&1
for line in "signal 15: stopping gracefully" "stopping: no new connections or renders" "stopped"; do
    grep -q "$line" "$WORK/server.log" || {
        tail -n 20 "$WORK/server.log" >&2
        die "'$line' is not in the log after podman stop"
    }
done
log "$BY_OPTION: stopped in $stop_seconds s with exit code 0, the drain logged"
log "summary: podman $(podman version --format '{{.Client.Version}}'), base images $base_how," \
    "build $build_seconds s ($build_how), ready $ready_seconds s, total $(($(date +%s) - START)) s"
