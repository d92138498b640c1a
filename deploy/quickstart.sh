#!/usr/bin/env bash
# The README's two Quick start commands. Each does every step it needs on a
# fresh Debian 12 machine: install the packages, configure, build, then
#   run   process the built-in cell (meshes, centre-lines, summary.json into
#         build/release/builtin-cell), render the first frame on the default
#         device and print where to look at it (the WebSocket server takes
#         over this job when it lands)
#   test  run the whole test suite: the g++ release build with every ctest
#         label, then the clang++ AddressSanitizer + UBSan build with the same
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
jobs=$(nproc)

usage() {
    echo "usage: deploy/quickstart.sh run|test" >&2
    exit 2
}

build() {
    cmake --preset "$1"
    cmake --build --preset "$1" -j "$jobs"
}

case "${1:-}" in
run)
    deploy/install-deps.sh
    build release
    # The built-in cell through the whole data stage (cached after the first run).
    build/release/pipeline/tools/marion-data --builtin --out "$root/build/release/builtin-cell"
    out="$root/build/release/first-frame.jpg"
    build/release/pipeline/tools/marion-render --width 1280 --height 720 --out "$out"
    echo "Marion rendered its first frame; open file://$out"
    ;;
test)
    deploy/install-deps.sh
    build release
    ctest --preset release -j "$jobs"
    build asan
    ctest --preset asan -j "$jobs"
    echo "quickstart: all tests passed (release and asan)"
    ;;
*)
    usage
    ;;
esac
