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

# prebuild PRESET [TARGET...]: configure, then start the build in the
# background at the lowest CPU priority (nice 19), its output in
# build/PRESET.log, while the previous stage's tests run. ctest -j keeps both
# cores busy only at first; then the server tests run one at a time (their
# lock) and the build takes what they leave idle, never their share: a nice 19
# process gets the CPU only when nothing else wants it.
background=""
background_preset=""
stop_background() {
    if [ -n "$background" ]; then
        kill -- "-$background" 2>/dev/null || kill "$background" 2>/dev/null || true
    fi
}
trap stop_background EXIT
prebuild() {
    local preset=$1
    shift
    cmake --preset "$preset"
    local log="build/$preset.log"
    echo "quickstart: building $preset in the background (output in $log)"
    if [ $# -gt 0 ]; then
        setsid nice -n 19 cmake --build --preset "$preset" -j "$jobs" --target "$@" >"$log" 2>&1 &
    else
        setsid nice -n 19 cmake --build --preset "$preset" -j "$jobs" >"$log" 2>&1 &
    fi
    background=$!
    background_preset=$preset
}
# prebuilt: waits for the background build; its output follows when it failed.
prebuilt() {
    local log="build/$background_preset.log"
    if ! wait "$background"; then
        background=""
        cat "$log"
        echo "quickstart: the $background_preset build failed (output above, in $log)" >&2
        exit 1
    fi
    background=""
    tail -n 1 "$log"
    echo "quickstart: the $background_preset build is done (output in $log)"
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
    # Each sanitizer build runs behind the tests before it (prebuild above):
    # tsan's, the smaller, behind the release tests; asan's behind the tsan
    # tests, whose server tests leave a core idle longest. The asan tests,
    # which keep both cores busy to the end, come last.
    # Races show in the unit tests (thread pools, the dispatcher, the frame
    # cache) and the server tests (every thread of the server at work).
    prebuild tsan marion-cpu-tests marion-server marion-render marion-scenes \
        marion-test-plugins
    ctest --preset release -j "$jobs"
    prebuilt
    prebuild asan
    ctest --preset tsan -j "$jobs"
    prebuilt
    ctest --preset asan -j "$jobs"
    echo "quickstart: all tests passed (release, asan and tsan)"
    ;;
*)
    usage
    ;;
esac
