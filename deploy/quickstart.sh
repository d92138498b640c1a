#!/usr/bin/env bash
# The README's two Quick start commands. Each does every step it needs on a
# fresh Debian 12 machine: install the packages, configure, build, then
#   run   build, then serve the built-in cell with marion-server on
#         MARION_HOST:MARION_PORT (default 127.0.0.1:8080) until Ctrl-C or
#         SIGTERM; extra arguments go to marion-server (--help lists them)
#   test  run the whole test suite: the g++ release build with every ctest
#         label; the clang++ AddressSanitizer + UBSan build with all but the
#         browser tests (they check the web client, which is the same
#         JavaScript either way; the server under the sanitizers is checked by
#         the server tests) and with the fuzz targets' bounded runs; then the
#         clang++ ThreadSanitizer build of what the unit and server tests
#         need, running those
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
    ctest --preset release -j "$jobs"
    build asan
    ctest --preset asan -j "$jobs"
    # Races show in the unit tests (thread pools, the dispatcher, the frame
    # cache) and the server tests (every thread of the server at work).
    build tsan marion-unit-tests marion-server marion-server-cli-tests marion-scenes \
        marion-test-plugins
    ctest --preset tsan -j "$jobs"
    echo "quickstart: all tests passed (release, asan and tsan)"
    ;;
*)
    usage
    ;;
esac
