#!/usr/bin/env bash
# The README's two Quick start commands. Each does every step it needs on a
# fresh Debian 12 machine: install the packages, configure, build, then
#   run   build, then serve the built-in cell with marion-server on
#         MARION_HOST:MARION_PORT (default 127.0.0.1:8080) until Ctrl-C or
#         SIGTERM; extra arguments go to marion-server (--help lists them)
#   test  run the whole test suite: the g++ release build with every ctest
#         label; the clang++ ThreadSanitizer build of what the unit and
#         server tests need, running the unit tests and the server tests
#         where threads meet (label races); then the clang++
#         AddressSanitizer + UBSan build with the unit, GL and golden tests,
#         the server tests where outside bytes are parsed (label memory) and
#         the fuzz targets' bounded runs (README.md, "Building by hand")
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
jobs=$(nproc)

usage() {
    echo "usage: deploy/quickstart.sh run [marion-server options]|test" >&2
    exit 2
}

# build PRESET [TARGET...]: configure, then build everything or the targets.
build() {
    local preset=$1
    shift
    cmake --preset "$preset"
    if [ $# -gt 0 ]; then
        cmake --build --preset "$preset" -j "$jobs" --target "$@"
    else
        cmake --build --preset "$preset" -j "$jobs"
    fi
}

# prebuild "PRESET [TARGET...]"...: configures each preset, then builds
# them one after another (each everything or its targets) in one background
# job at the lowest CPU priority, nice 19, each build's output in
# build/PRESET.log and its exit code in build/PRESET.status, while tests run.
# ctest -j keeps both cores busy only at first; then the server tests run one
# at a time (their lock) and the builds take what they leave idle. One build
# at a time: two at once slowed the release tests from 6 to 10.5 minutes.
background=""
stop_background() {
    if [ -n "$background" ]; then
        kill -- "-$background" 2>/dev/null || kill "$background" 2>/dev/null || true
    fi
}
trap stop_background EXIT
prebuild() {
    local spec preset script=""
    for spec in "$@"; do
        read -r -a words <<<"$spec"
        preset=${words[0]}
        cmake --preset "$preset"
        rm -f "build/$preset.status"
        script+="cmake --build --preset $preset -j $jobs"
        if [ ${#words[@]} -gt 1 ]; then
            script+=" --target ${words[*]:1}"
        fi
        script+=" >build/$preset.log 2>&1; echo \$? >build/$preset.status; "
        echo "quickstart: $preset builds in the background (output in build/$preset.log)"
    done
    setsid nice -n 19 bash -c "$script" &
    background=$!
}
# prebuilt PRESET: waits for its background build; its output follows when
# it failed.
prebuilt() {
    local preset=$1 log="build/$1.log" status="build/$1.status" since=$SECONDS
    while [ ! -s "$status" ]; do
        if ! kill -0 "$background" 2>/dev/null && [ ! -s "$status" ]; then
            echo "quickstart: the background builds stopped before $preset's ended" >&2
            exit 1
        fi
        sleep 1
    done
    if [ "$(cat "$status")" != 0 ]; then
        cat "$log"
        echo "quickstart: the $preset build failed (output above, in $log)" >&2
        exit 1
    fi
    tail -n 1 "$log"
    echo "quickstart: the $preset build is done (output in $log), waited for" \
        "$((SECONDS - since)) s, $SECONDS s into the run"
}

case "${1:-}" in
run)
    shift
    deploy/install-deps.sh
    build release
    echo "quickstart: starting marion-server (Ctrl-C stops it gracefully)"
    exec build/release/server/marion-server --host "${MARION_HOST:-127.0.0.1}" \
        --port "${MARION_PORT:-8080}" "$@"
    ;;
test)
    deploy/install-deps.sh
    build release
    # The sanitizer builds run behind the tests, one after the other:
    # tsan's, the smaller and needed first, then asan's, which goes on
    # behind the tsan tests. The asan tests, which keep both cores busy to
    # the end, come last.
    # Races show in the unit tests (thread pools, the dispatcher, the frame
    # cache) and the server tests (every thread of the server at work).
    prebuild "tsan marion-cpu-tests marion-server marion-render marion-scenes marion-test-plugins" \
        asan
    echo "quickstart: the release build is done, $SECONDS s into the run"
    ctest --preset release -j "$jobs"
    prebuilt tsan
    ctest --preset tsan -j "$jobs"
    prebuilt asan
    ctest --preset asan -j "$jobs"
    echo "quickstart: all tests passed (release, asan and tsan) in $SECONDS s"
    ;;
*)
    usage
    ;;
esac
