#!/usr/bin/env bash
# Load test of marion-server with Artillery (marion.yml, processor.js), inside
# a network namespace of its own that has only the loopback interface: the
# server listens on 127.0.0.1 there and no traffic can leave the machine.
#
#   bench/server/artillery/run.sh [--server PATH] [--duration S] [--rate N]
#       [--ramp S] [--frames N] [--size WxH] [--port P] [--out DIR]
#       [--server-args "..."] [--ready-timeout S]
#
# Install Artillery first (the namespace has no network):
#   (cd bench/server/artillery && npm ci --no-audit --no-fund)
#
# See bench/server/artillery/README.md.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/../../.." && pwd)

server="$repo/build/release/server/marion-server"
duration=60
rate=1
ramp=0
frames=10
size=320x180
port=8080
out=/tmp/marion-artillery
server_args=""
balancer=least-queue
frame_cache_mb=0
limits=open
ready_timeout=600

usage() {
    cat <<EOF
usage: $0 [options]

Starts marion-server on 127.0.0.1 inside a loopback-only network namespace
(unshare -n) with its frame cache off (every frame is rendered) and its
per-connection limits opened up, runs Artillery's marion.yml against it,
stops it with SIGTERM and prints frames, errors and the frame round-trip
percentiles from Artillery's JSON report.

  --server PATH      marion-server binary (default: $server)
  --duration S       seconds of steady arrivals (default: $duration)
  --rate N           new virtual users per second in the steady phase (default: $rate); a
                     fraction such as 0.2 spreads rate x duration users evenly over it
  --ramp S           seconds of arrivals ramping from 1/s to --rate first; 0: none (default: $ramp)
  --frames N         renders per virtual user, one at a time (default: $frames)
  --size WxH         frame size (default: $size)
  --port P           port inside the namespace; 0: any free one (default: $port)
  --out DIR          results folder (default: $out)
  --balancer NAME    marion-server --balancer (default: $balancer; its default, cost, times a
                     cost table first, minutes on llvmpipe, and dispatches the same with one worker)
  --frame-cache-mb MB marion-server --frame-cache-mb (default: $frame_cache_mb: off, every frame rendered)
  --default-limits   keep marion-server's own limits (--max-render-rate, --max-queue,
                     --max-connections, --idle-timeout) instead of opening them up
  --server-args ARGS more marion-server options, e.g. "--workers 2" (not one of the above:
                     marion-server refuses an option given twice)
  --ready-timeout S  longest wait for /readyz and the cost table (default: $ready_timeout)
  -h, --help         this help

Writes DIR/report.json (Artillery), artillery.log, server.out, server.log,
metrics.txt and status.json (the server's /metrics and /api/status before
it stopped), host.txt (cores and load average before and after), summary.txt
and summary.json.
EOF
}

die() {
    echo "run.sh: $*" >&2
    exit 2
}

original_args=("$@")
while [[ $# -gt 0 ]]; do
    case "$1" in
        --server) server=$2; shift 2 ;;
        --duration) duration=$2; shift 2 ;;
        --rate) rate=$2; shift 2 ;;
        --ramp) ramp=$2; shift 2 ;;
        --frames) frames=$2; shift 2 ;;
        --size) size=$2; shift 2 ;;
        --port) port=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --balancer) balancer=$2; shift 2 ;;
        --frame-cache-mb) frame_cache_mb=$2; shift 2 ;;
        --default-limits) limits=default; shift ;;
        --server-args) server_args=$2; shift 2 ;;
        --ready-timeout) ready_timeout=$2; shift 2 ;;
        -h|--help) usage; exit 0 ;;
        *) usage >&2; die "unknown option: $1" ;;
    esac
done

number='^[0-9]+([.][0-9]+)?$'
integer='^[0-9]+$'
[[ $duration =~ $number ]] || die "--duration must be a number of seconds, not '$duration'"
[[ $rate =~ $number ]] || die "--rate must be a number, not '$rate'"
[[ $ramp =~ $number ]] || die "--ramp must be a number of seconds, not '$ramp'"
[[ $ramp == 0 || $rate =~ $integer ]] || die "--ramp needs a whole --rate (Artillery ramps whole arrival rates)"
[[ $frames =~ $integer && $frames -ge 1 ]] || die "--frames must be an integer >= 1, not '$frames'"
[[ $size =~ ^([0-9]+)x([0-9]+)$ ]] || die "--size must be WIDTHxHEIGHT, not '$size'"
width=${BASH_REMATCH[1]}
height=${BASH_REMATCH[2]}
[[ $port =~ $integer && $port -le 65535 ]] || die "--port must be 0..65535, not '$port'"
[[ $frame_cache_mb =~ $integer ]] || die "--frame-cache-mb must be an integer, not '$frame_cache_mb'"
[[ $ready_timeout =~ $integer ]] || die "--ready-timeout must be an integer, not '$ready_timeout'"

artillery="$here/node_modules/.bin/artillery"
if [[ ! -x $artillery ]]; then
    die "Artillery is not installed in $here/node_modules; install it (with network, outside the namespace) with:
    (cd $here && npm ci --no-audit --no-fund)"
fi
command -v node >/dev/null || die "node is not on PATH (Artillery needs Node.js >= 18.16.1)"
command -v curl >/dev/null || die "curl is not on PATH (used to wait for /readyz)"
[[ -x $server ]] || die "no marion-server at $server (build it: cmake --preset release && cmake --build --preset release, or pass --server PATH)"

# --- into a loopback-only network namespace -----------------------------------
if [[ ${MARION_ARTILLERY_IN_NETNS:-} != 1 ]]; then
    command -v unshare >/dev/null || die "unshare (util-linux) is not on PATH"
    if [[ $EUID -eq 0 ]]; then
        namespace=(unshare --net)
    else
        # Without root, a user namespace where the kernel allows it.
        namespace=(unshare --map-root-user --net)
    fi
    exec "${namespace[@]}" -- env MARION_ARTILLERY_IN_NETNS=1 bash "${BASH_SOURCE[0]}" "${original_args[@]}"
fi

ip link set lo up || die "could not bring up lo in the namespace"
# Refuse to run anywhere but in a namespace with nothing but lo.
others=$(ip -o link show | awk -F': ' '$2 != "lo" {print $2}')
[[ -z $others ]] || die "this namespace has interfaces other than lo ($others); refusing to run"

mkdir -p "$out"
out=$(cd "$out" && pwd)
rm -f "$out"/{report.json,artillery.log,server.out,server.log,metrics.txt,status.json,host.txt,summary.txt,summary.json}

server_pid=""
stop_server() {
    if [[ -n $server_pid ]] && kill -0 "$server_pid" 2>/dev/null; then
        kill -TERM "$server_pid" 2>/dev/null || true
        # Its graceful stop finishes the queued renders (--drain-timeout 30).
        for _ in $(seq 1 400); do
            kill -0 "$server_pid" 2>/dev/null || break
            sleep 0.1
        done
        if kill -0 "$server_pid" 2>/dev/null; then
            echo "run.sh: marion-server did not stop within 40 s of SIGTERM; killing it" >&2
            kill -KILL "$server_pid" 2>/dev/null || true
        fi
        wait "$server_pid" 2>/dev/null || true
    fi
    server_pid=""
}
trap stop_server EXIT

read -r -a extra <<<"$server_args"
# By default the frame cache is off so that every render is rendered, and
# the per-connection rate limit, the queue and connection caps and the idle
# timeout are opened up (as bench/server/load.py does) so that they do not
# shape the curve; no hot reload of shaders or scenes while measuring.
limit_args=()
if [[ $limits == open ]]; then
    limit_args=(--max-render-rate 10000 --max-queue 1024 --max-connections 1024 --idle-timeout 3600)
fi
"$server" --host 127.0.0.1 --port "$port" --frame-cache-mb "$frame_cache_mb" "${limit_args[@]}" \
    --watch-shaders 0 --watch-scenes 0 --balancer "$balancer" --log-level warn "${extra[@]}" \
    </dev/null >"$out/server.out" 2>"$out/server.log" &
server_pid=$!
echo "run.sh: started $server (pid $server_pid) in a loopback-only network namespace"

listening=""
for _ in $(seq 1 $((ready_timeout * 10))); do
    if ! kill -0 "$server_pid" 2>/dev/null; then
        tail -n 20 "$out/server.log" >&2 || true
        die "marion-server exited before listening (see $out/server.log)"
    fi
    listening=$(grep -Eo 'listening on http://127\.0\.0\.1:[0-9]+' "$out/server.out" || true)
    [[ -n $listening ]] && break
    sleep 0.1
done
[[ -n $listening ]] || die "marion-server did not say 'listening on' within $ready_timeout s"
port=${listening##*:}
base="http://127.0.0.1:$port"
echo "run.sh: $listening"

# Ready: data loaded, workers warmed up and, with the cost balancer, the
# cost table built (about a minute on llvmpipe the first time; it is kept
# in the processed-data cache) and its settings timed.
ready=""
started=$SECONDS
while ((SECONDS - started < ready_timeout)); do
    kill -0 "$server_pid" 2>/dev/null || die "marion-server exited while starting (see $out/server.log)"
    if curl -sf -o /dev/null "$base/readyz" &&
        ! curl -sf "$base/api/costs" | grep -Eq '"settings_pending": *true'; then
        ready=1
        break
    fi
    sleep 0.5
done
[[ -n $ready ]] || die "marion-server not ready within $ready_timeout s (see $out/server.log)"
echo "run.sh: ready after $((SECONDS - started)) s"

if [[ $rate =~ $integer ]]; then
    phases="{\"name\": \"steady\", \"duration\": $duration, \"arrivalRate\": $rate}"
else
    # Artillery's arrivalRate is a whole number; below that, spread
    # rate x duration arrivals evenly over the phase.
    count=$(awk -v r="$rate" -v d="$duration" 'BEGIN {n = int(r * d + 0.5); print (n < 1 ? 1 : n)}')
    phases="{\"name\": \"steady\", \"duration\": $duration, \"arrivalCount\": $count}"
fi
if [[ $ramp != 0 ]]; then
    phases="{\"name\": \"ramp\", \"duration\": $ramp, \"arrivalRate\": 1, \"rampTo\": $rate}, $phases"
fi
overrides="{\"config\": {\"phases\": [$phases]}}"
variables="{\"frames\": $frames, \"width\": $width, \"height\": $height}"
echo "run.sh: artillery: phases [$phases], variables $variables"

echo "before: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)" >"$out/host.txt"
status=0
(
    cd "$here"
    ARTILLERY_DISABLE_TELEMETRY=true "$artillery" run marion.yml \
        --target "ws://127.0.0.1:$port/ws" -v "$variables" --overrides "$overrides" \
        --output "$out/report.json"
) 2>&1 | tee "$out/artillery.log" || status=$?
# With pipefail the pipeline fails with Artillery's status when it fails.
[[ $status -eq 0 ]] || echo "run.sh: artillery exited with status $status" >&2

echo "after:  $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)" >>"$out/host.txt"
curl -sf -o "$out/metrics.txt" "$base/metrics" || echo "run.sh: could not read $base/metrics" >&2
curl -sf -o "$out/status.json" "$base/api/status" || echo "run.sh: could not read $base/api/status" >&2
stop_server
echo "run.sh: marion-server stopped"

[[ -s $out/report.json ]] || die "Artillery wrote no report ($out/artillery.log)"
echo
echo "== marion-server under Artillery: ${size}, $frames frames per user, ramp ${ramp} s, $rate users/s for $duration s, balancer $balancer, frame cache $frame_cache_mb MiB, $limits limits $server_args =="
node "$here/summarize.js" "$out/report.json" --metrics "$out/metrics.txt" \
    --json "$out/summary.json" | tee "$out/summary.txt"
tee -a "$out/summary.txt" <"$out/host.txt"
echo "results in $out"
exit "$status"
