#!/bin/bash
# Marion against VTK 9.1 on the same cell, the same llvmpipe and the same
# 1280x720 frame, one after the other in one run:
#   1. marion-data writes the processed cell's meshes and centre-lines,
#   2. VTK renders them the way a scientist would (run_vtk_reference.sh:
#      translucent membrane with depth peeling, nucleus, fibres as tubes),
#   3. marion-cell-bench renders Marion's composite and full illustrative
#      frame (metaballs, contours, OIT, ambient occlusion, fog) of the same cell.
# Prints the frame times and their ratio; writes OUT_DIR/comparison.json.
# With --rounds N, steps 2 and 3 alternate N times and the ratios of every
# round are printed with their median: VTK's own frame time moves by 20 %
# or more between minutes on a shared machine, so one pair is not enough.
#
#   bench/vtk/compare.sh [--rounds N] builtin|cell06 OUT_DIR [BUILD_DIR]
# Needs: deploy/install-deps.sh --bench, and a release build (cmake --preset release).
set -euo pipefail

die() {
    echo "compare: error: $*" >&2
    exit 2
}
rounds=1
if [[ ${1:-} == --rounds ]]; then
    [[ ${2:-} =~ ^[1-9][0-9]?$ ]] || die "--rounds takes a count of 1..99, not '${2:-}'"
    rounds=$2
    shift 2
fi
[[ $# -ge 2 ]] || die "usage: $0 [--rounds N] builtin|cell06 OUT_DIR [BUILD_DIR]"
cell=$1
out=$2
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
build=${3:-$root/build/release}
data=$build/tools/marion-data
render=$build/tools/marion-render
bench=$build/bench/marion-cell-bench
[[ -x $data && -x $render && -x $bench ]] || die "build $build first (cmake --preset release && cmake --build --preset release)"
mkdir -p "$out"

case $cell in
builtin)
    source_args=(--builtin)
    render_args=()
    ;;
cell06)
    manifest=$root/../shared/data/allen-hipsc-cell06/cell06.manifest.json
    [[ -f $manifest ]] || die "$manifest is absent (../shared/data)"
    source_args=(--manifest "$manifest")
    render_args=(--manifest "$manifest")
    ;;
*) die "cell must be builtin or cell06, not '$cell'" ;;
esac

echo "compare: exporting $cell with marion-data" >&2
"$data" "${source_args[@]}" --out "$out/$cell" >/dev/null
# Marion's framing camera, so VTK renders the very same view.
"$render" "${render_args[@]}" --width 1280 --height 720 --out "$out/marion-$cell.png" \
    --report "$out/marion-$cell-report.json" >/dev/null 2>&1 ||
    die "marion-render could not render $cell"
read -r eye target up fov < <(/usr/bin/python3 - "$out/marion-$cell-report.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))["camera"]
v = lambda x: ",".join(f"{a:.6g}" for a in x)
print(v(c["eye"]), v(c["target"]), v(c["up"]), c["fov_deg"])
PY
)
pairs=()
for ((round = 1; round <= rounds; ++round)); do
    suffix=$([[ $rounds -gt 1 ]] && echo "-$round" || true)
    echo "compare: VTK${suffix:+ (round $round of $rounds)}" >&2
    # VTK times a turntable of 30 frames starting at Marion's view.
    "$here/run_vtk_reference.sh" "$out/$cell" "$out" --eye="$eye" --target="$target" --up="$up" \
        --fov="$fov" --frames 30
    [[ -z $suffix ]] || mv "$out/vtk-$cell.json" "$out/vtk-$cell$suffix.json"
    echo "compare: Marion" >&2
    "$bench" --benchmark_filter="BM_CellFrame/$cell/(composite|illustrative)/" \
        --benchmark_min_time=3 --benchmark_format=json \
        --benchmark_out="$out/marion-$cell$suffix.json" --benchmark_out_format=json >/dev/null
    pairs+=("$out/vtk-$cell$suffix.json" "$out/marion-$cell$suffix.json")
done

/usr/bin/python3 - "$out/comparison.json" "${pairs[@]}" <<'PY'
import json, statistics, sys
rounds = []
for vtk_path, marion_path in zip(sys.argv[2::2], sys.argv[3::2]):
    vtk = json.load(open(vtk_path))
    marion = json.load(open(marion_path))
    vtk_ms = vtk["frame_ms"]["median"]
    result = {"vtk_ms": vtk_ms, "vtk_layers": vtk["layers"], "vtk_gl_renderer": vtk["gl_renderer"]}
    if len(rounds) > 0 or len(sys.argv) > 4:
        print(f"round {len(rounds) + 1}:")
    print(f"VTK 9.1 ({','.join(vtk['layers'])}, depth peeling {vtk['depth_peeling_used']}): "
          f"{vtk_ms:.1f} ms/frame")
    for b in marion["benchmarks"]:
        ms = b["real_time"]
        name = b["name"].split("/")[2]
        result[f"marion_{name}_ms"] = ms
        result[f"ratio_{name}"] = ms / vtk_ms
        print(f"Marion {name}: {ms:.1f} ms/frame = {ms / vtk_ms:.2f} x VTK")
    rounds.append(result)
summary = dict(rounds[0]) if len(rounds) == 1 else {"rounds": rounds}
if len(rounds) > 1:
    for key in [k for k in rounds[0] if k.startswith("ratio_")]:
        ratios = [r[key] for r in rounds]
        summary[f"median_{key}"] = statistics.median(ratios)
        print(f"median over {len(rounds)} rounds, {key[6:]}: {statistics.median(ratios):.2f} x VTK "
              f"(rounds {min(ratios):.2f}..{max(ratios):.2f})")
json.dump(summary, open(sys.argv[1], "w"), indent=2)
PY
