#!/usr/bin/env bash
# The README's two Quick start commands. Each does every step it needs on a
# fresh Debian 12 machine: install the packages, configure, build, then
#   run   build, then serve the built-in cell with marion-server on
#         MARION_HOST:MARION_PORT (default 127.0.0.1:8080) until Ctrl-C or
#         SIGTERM; extra arguments go to marion-server (--help lists them)
#   test  run the whole test suite: the g++ release build with every ctest
#         label; the clang++ ThreadSanitizer build of what the unit and
#         server tests need, running those; then the clang++ AddressSanitizer
#         + UBSan build with all but the browser and deploy tests (they
#         check the web client, which is the same JavaScript either way, and
#         the proxy's configuration; the server under the sanitizers is
#         checked by the server tests) and with the fuzz
#         targets' bounded runs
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

# prebuild PRESET NICE [TARGET...]: configure, then start the build of
# everything or the targets in the background at CPU priority NICE, its
# output in build/PRESET.log, while tests run. The tests run at priority 0
# and take the CPU first; a build at 10 gets about a tenth of a contended
# core and one at 19 about a seventieth, so of two builds behind the same
# tests the one at 10 finishes first, and both use every idle cycle: ctest
# -j keeps both cores busy only at first, then the server tests run one at
# a time (their lock).
declare -A background=()
stop_background() {
    local pid
    for pid in "${background[@]}"; do
        kill -- "-$pid" 2>/dev/null || kill "$pid" 2>/dev/null || true
    done
}
trap stop_background EXIT
prebuild() {
    local preset=$1 priority=$2
    shift 2
    cmake --preset "$preset"
    local log="build/$preset.log"
    echo "quickstart: building $preset in the background at nice $priority (output in $log)"
    if [ $# -gt 0 ]; then
        setsid nice -n "$priority" cmake --build --preset "$preset" -j "$jobs" --target "$@" \
            >"$log" 2>&1 &
    else
        setsid nice -n "$priority" cmake --build --preset "$preset" -j "$jobs" >"$log" 2>&1 &
    fi
    background[$preset]=$!
}
# prebuilt PRESET: waits for its background build; its output follows when
# it failed.
prebuilt() {
    local preset=$1 log="build/$1.log"
    local pid=${background[$preset]}
    unset "background[$preset]"
    if ! wait "$pid"; then
        cat "$log"
        echo "quickstart: the $preset build failed (output above, in $log)" >&2
        exit 1
    fi
    tail -n 1 "$log"
    echo "quickstart: the $preset build is done (output in $log)"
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
    # Both sanitizer builds run behind the release tests: tsan's, the
    # smaller and needed first, at nice 10; asan's at nice 19, going on
    # behind the tsan tests. The asan tests, which keep both cores busy to
    # the end, come last.
    # Races show in the unit tests (thread pools, the dispatcher, the frame
    # cache) and the server tests (every thread of the server at work).
    prebuild tsan 10 marion-cpu-tests marion-server marion-render marion-scenes \
        marion-test-plugins
    prebuild asan 19
    ctest --preset release -j "$jobs"
    prebuilt tsan
    ctest --preset tsan -j "$jobs"
    prebuilt asan
    ctest --preset asan -j "$jobs"
    echo "quickstart: all tests passed (release, asan and tsan)"
    ;;
*)
    usage
    ;;
esac
