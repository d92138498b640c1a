#!/usr/bin/env bash
# Side by side: the cell frame (marion-cell-bench) and the server under load
# (bench/server/load.py) for two build trees, alternated A B A B so drift in
# the machine's load falls on both. For refactors that must not change the
# figures (bench/README.md, "Refactors measured side by side").
#
#   bench/refactor/side_by_side.sh BEFORE_BUILD AFTER_BUILD OUT_DIR [ROUNDS]
#
# BEFORE_BUILD and AFTER_BUILD are release build trees (build/release of two
# checkouts) with marion-cell-bench, marion-server and the scenes built.
set -euo pipefail
if (($# < 3)); then
    sed -n '2,10p' "$0" >&2
    exit 2
fi
before=$1 after=$2 out=$3 rounds=${4:-2}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
mkdir -p "$out"
cases='BM_CellFrame/(builtin|cell06)/(composite|illustrative)/'
for ((round = 1; round <= rounds; ++round)); do
    for side in before after; do
        build=${!side}
        echo "side_by_side: round $round, $side ($build)" >&2
        "$build/bench/marion-cell-bench" --benchmark_filter="$cases" --benchmark_min_time=1 \
            --benchmark_out="$out/cell-$side-$round.json" --benchmark_out_format=json \
            >/dev/null 2>&1
        /usr/bin/python3 "$here/bench/server/load.py" --server "$build/server/marion-server" \
            --clients 1,4 --sizes 640x360,1280x720 --seconds 8 \
            --out "$out/load-$side-$round.csv" >/dev/null
    done
done
/usr/bin/python3 "$here/bench/refactor/summarise.py" "$out"
