#!/bin/bash
# Runs vtk_reference.py on one marion-data cell folder under a private Xvfb with
# Mesa's llvmpipe (the rasteriser Marion's tests use), and writes
# OUT_DIR/vtk-<cellname>.json and OUT_DIR/vtk-<cellname>.png.
#
#   bench/vtk/run_vtk_reference.sh CELL_DIR OUT_DIR [extra vtk_reference.py args]
#
# Debian's python3-vtk9 renders only through X11, hence Xvfb; -noreset keeps the
# server from resetting when VTK closes its last connection.
set -euo pipefail

usage() {
    echo "usage: $0 CELL_DIR OUT_DIR [extra vtk_reference.py arguments]" >&2
    exit 2
}
die() {
    echo "run_vtk_reference: error: $*" >&2
    exit 2
}

[[ $# -ge 2 ]] || usage
cell_dir=$1
out_dir=$2
shift 2

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
python=/usr/bin/python3 # Debian's interpreter: the one python3-vtk9 installs into

[[ -d $cell_dir ]] || die "cell folder '$cell_dir' does not exist"
[[ -x $python ]] || die "$python is missing (install Debian's python3)"
if ! vtk_version=$("$python" -c 'import vtk; print(vtk.vtkVersion.GetVTKVersion())' 2>/dev/null); then
    die "$python cannot import vtk; install Debian's python3-vtk9 (apt-get install python3-vtk9)"
fi
"$python" -c 'import numpy' 2>/dev/null ||
    die "$python cannot import numpy; install Debian's python3-numpy"
command -v Xvfb >/dev/null || die "Xvfb is missing; install Debian's xvfb (apt-get install xvfb)"
mkdir -p "$out_dir" || die "cannot create output folder '$out_dir'"

cell_name=$(basename "$(cd "$cell_dir" && pwd)")
json="$out_dir/vtk-$cell_name.json"
png="$out_dir/vtk-$cell_name.png"

xvfb_log=$(mktemp)
xvfb_pid=""
cleanup() {
    if [[ -n $xvfb_pid ]]; then
        kill "$xvfb_pid" 2>/dev/null || true
        wait "$xvfb_pid" 2>/dev/null || true
    fi
    rm -f "$xvfb_log"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# Try display numbers whose lock file and socket are absent; another user may
# take one between the check and Xvfb's start, so a server that exits at
# start-up moves on to the next number.
display=""
for n in $(seq 90 189); do
    [[ -e /tmp/.X$n-lock || -e /tmp/.X11-unix/X$n ]] && continue
    Xvfb ":$n" -screen 0 1920x1080x24 -noreset -nolisten tcp >"$xvfb_log" 2>&1 &
    xvfb_pid=$!
    for _ in $(seq 100); do # at most 10 s for the socket to appear
        [[ -S /tmp/.X11-unix/X$n ]] && break
        kill -0 "$xvfb_pid" 2>/dev/null || break
        sleep 0.1
    done
    if [[ -S /tmp/.X11-unix/X$n ]] && kill -0 "$xvfb_pid" 2>/dev/null; then
        display=$n
        break
    fi
    kill "$xvfb_pid" 2>/dev/null || true
    wait "$xvfb_pid" 2>/dev/null || true
    xvfb_pid=""
done
if [[ -z $display ]]; then
    cat "$xvfb_log" >&2
    die "could not start Xvfb on any display between :90 and :189 (last log above)"
fi

export DISPLAY=":$display"
export LIBGL_ALWAYS_SOFTWARE=1 # Mesa's llvmpipe, as in Marion's tests

echo "run_vtk_reference: VTK $vtk_version on Xvfb $DISPLAY, cell '$cell_name'" >&2
"$python" "$here/vtk_reference.py" --cell "$cell_dir" --out-json "$json" --screenshot "$png" \
    "$@" >/dev/null

renderer=$("$python" - "$json" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
print(r["gl_renderer"], "|", r["gl_version"])
EOF
)
summary=$("$python" - "$json" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
f = r["frame_ms"]
c = r["frame_cpu_ms"]
print("{}x{} layers={} triangles={} setup={:.2f} s frame median={:.1f} ms p90={:.1f} ms "
      "cpu median={:.1f} ms depth_peeling_used={} load={:.2f}".format(
          r["width"], r["height"], ",".join(r["layers"]), r["triangles_total"], r["setup_s"],
          f["median"], f["p90"], c["median"], r["depth_peeling_used"], r["load_average_1min"]))
EOF
)
echo "run_vtk_reference: GL renderer: $renderer" >&2
case $renderer in
*llvmpipe*) ;;
*) echo "run_vtk_reference: warning: the renderer is not llvmpipe; times are not comparable" >&2 ;;
esac
echo "run_vtk_reference: $summary" >&2
echo "run_vtk_reference: wrote $json and $png" >&2
