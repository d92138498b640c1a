#!/bin/bash
# Marion against VTK 9.1 on the same cell, the same llvmpipe and the same
# 1280x720 frame, one after the other in one run:
#   1. marion-data writes the processed cell's meshes and centre-lines,
#   2. VTK renders them the way a scientist would (run_vtk_reference.sh:
#      translucent membrane with depth peeling, nucleus, fibres as tubes),
#   3. marion-cell-bench renders Marion's composite and full illustrative
#      frame (metaballs, contours, OIT, ambient occlusion, fog) of the same cell.
# Prints the frame times and their ratio; writes OUT_DIR/comparison.json.
#
#   bench/vtk/compare.sh builtin|cell06 OUT_DIR [BUILD_DIR]
# Needs: deploy/install-deps.sh --bench, and a release build (cmake --preset release).
set -euo pipefail

die() {
    echo "compare: error: $*" >&2
    exit 2
}
[[ $# -ge 2 ]] || die "usage: $0 builtin|cell06 OUT_DIR [BUILD_DIR]"
cell=$1
out=$2
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
build=${3:-$root/build/release}
data=$build/pipeline/tools/marion-data
render=$build/pipeline/tools/marion-render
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
echo "compare: VTK" >&2
# VTK times a turntable of 30 frames starting at Marion's view.
"$here/run_vtk_reference.sh" "$out/$cell" "$out" --eye="$eye" --target="$target" --up="$up" \
    --fov="$fov" --frames 30
echo "compare: Marion" >&2
"$bench" --benchmark_filter="BM_CellFrame/$cell/(composite|illustrative)/" \
    --benchmark_min_time=3 --benchmark_format=json --benchmark_out="$out/marion-$cell.json" \
    --benchmark_out_format=json >/dev/null

/usr/bin/python3 - "$out/vtk-$cell.json" "$out/marion-$cell.json" "$out/comparison.json" <<'PY'
import json, sys
vtk = json.load(open(sys.argv[1]))
marion = json.load(open(sys.argv[2]))
vtk_ms = vtk["frame_ms"]["median"]
result = {"vtk_ms": vtk_ms, "vtk_layers": vtk["layers"], "vtk_gl_renderer": vtk["gl_renderer"]}
print(f"VTK 9.1 ({','.join(vtk['layers'])}, depth peeling {vtk['depth_peeling_used']}): "
      f"{vtk_ms:.1f} ms/frame")
for b in marion["benchmarks"]:
    ms = b["real_time"]
    name = b["name"].split("/")[2]
    result[f"marion_{name}_ms"] = ms
    result[f"ratio_{name}"] = ms / vtk_ms
    print(f"Marion {name}: {ms:.1f} ms/frame = {ms / vtk_ms:.2f} x VTK")
json.dump(result, open(sys.argv[3], "w"), indent=2)
PY
