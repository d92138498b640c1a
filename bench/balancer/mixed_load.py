#!/usr/bin/python3
"""Mixed-workload benchmark of marion-server's dispatch policies (paper §5.4.2):
the same open-loop Poisson stream of renders with random visibility masks
against the real server, once per --balancer policy, side by side.

For each policy the script starts its own server (--workers 2 by default),
measures the server's capacity briefly (closed loops that keep every worker
busy), then sends renders at exponentially distributed intervals at
--load x capacity for --seconds. The arrival rate is the capacity measured on
the first policy's server, so that every policy gets the same offered load.
Each render has a uniformly random visibility mask over the layers of the
welcome message ({"membrane.visible": true, ...}), a size from --sizes and a
camera on the framing orbit. Renders go out on a pool of connections, each
new render on an idle one; only when none is idle does a render go on a busy
connection, where it may replace a waiting one (answered "dropped", counted).

    /usr/bin/python3 bench/balancer/mixed_load.py \
        --server build/release/server/marion-server --seconds 60 \
        --out bench/balancer/mixed-llvmpipe.csv

End-to-end latency is from sending `render` to the last byte of the JPEG, for
the renders sent inside the measured window (the script waits for their
answers after it); throughput counts the frames that arrive inside it.
See bench/balancer/README.md.
"""
import argparse
import asyncio
import csv
import json
import math
import os
import random
import shutil
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "server"))
import load  # noqa: E402  (bench/server/load.py: server start-up, WebSocket helpers)

POLICIES = ("cost", "least-queue", "round-robin")


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", required=True, help="the marion-server binary")
    parser.add_argument("--server-args", default="", help="more options for every server")
    parser.add_argument("--policies", default=",".join(POLICIES),
                        help="comma-separated, in order (default cost,least-queue,round-robin)")
    parser.add_argument("--workers", type=int, default=2, help="render workers (default 2)")
    parser.add_argument("--sample-views", type=int, default=1,
                        help="cost table: viewpoints per mask (default 1, a short start-up)")
    parser.add_argument("--sample-repeats", type=int, default=1,
                        help="cost table: repetitions per viewpoint (default 1)")
    parser.add_argument("--sizes", default="640x360,1280x720",
                        help="comma-separated WIDTHxHEIGHT, drawn uniformly "
                             "(default 640x360,1280x720)")
    parser.add_argument("--load", type=float, default=0.9,
                        help="offered load, a fraction of the measured capacity (default 0.9)")
    parser.add_argument("--rate", type=float, default=None,
                        help="arrivals per second instead of --load x measured capacity")
    parser.add_argument("--capacity-seconds", type=float, default=15,
                        help="seconds of the capacity measurement (default 15)")
    parser.add_argument("--seconds", type=float, default=60,
                        help="measured seconds per policy (default 60)")
    parser.add_argument("--warmup", type=float, default=5,
                        help="seconds of arrivals before measuring (default 5)")
    parser.add_argument("--drain", type=float, default=120,
                        help="seconds to wait for the last answers (default 120)")
    parser.add_argument("--connections", type=int, default=128,
                        help="WebSockets the renders are spread over (default 128)")
    parser.add_argument("--quality", type=int, default=85, help="JPEG quality (default 85)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", help="write the per-policy results as CSV here")
    parser.add_argument("--samples-out", help="write every render (CSV) here")
    args = parser.parse_args()
    args.policies = [p for p in args.policies.split(",") if p]
    for policy in args.policies:
        if policy not in POLICIES:
            parser.error(f"--policies: {policy!r} is not one of {', '.join(POLICIES)}")
    args.sizes = [load.parse_size(s) for s in args.sizes.split(",")]
    return args


class Connection:
    """One WebSocket and the renders it has out; a reader task matches the
    answers to them by id (ids are unique per connection)."""

    def __init__(self, ws, on_answer):
        self.ws = ws
        self.pending = {}  # id -> request record
        self.next_id = 0
        self.on_answer = on_answer
        self.reader = asyncio.create_task(self.read())

    async def read(self):
        try:
            while True:
                message, _ = await load.receive_answer(self.ws)
                now = time.monotonic()
                record = self.pending.pop(message.get("id"), None)
                if record is not None:
                    record["answered"] = now
                    record["message"] = message
                    self.on_answer(record)
        except (asyncio.CancelledError, load.websockets.ConnectionClosed):
            pass

    async def send(self, record, request):
        request["id"] = record["id"] = self.next_id
        self.next_id += 1
        self.pending[record["id"]] = record
        record["sent"] = time.monotonic()
        await self.ws.send(json.dumps(request))

    async def close(self):
        self.reader.cancel()
        await self.ws.close()


class Workload:
    """Random renders: a uniform visibility mask over the layers, a size, and
    a camera on the framing orbit (so that no two frames are alike)."""

    def __init__(self, welcome, sizes, quality, seed):
        names = {p["name"] for p in welcome["schema"]["parameters"]}
        self.layers = [layer["name"] for layer in welcome["layers"]
                       if f"{layer['name']}.visible" in names]
        self.welcome, self.sizes, self.quality = welcome, sizes, quality
        self.random = random.Random(seed)

    def draw(self):
        mask = self.random.getrandbits(len(self.layers)) if self.layers else 0
        width, height = self.sizes[self.random.randrange(len(self.sizes))]
        angle = self.random.uniform(0, 2 * math.pi)
        params = {f"{name}.visible": bool((mask >> i) & 1) for i, name in enumerate(self.layers)}
        request = {"type": "render", "width": width, "height": height, "quality": self.quality,
                   "camera": load.orbit_camera(self.welcome, angle), "params": params}
        return {"mask": mask, "width": width, "height": height}, request


async def open_connections(url, count, on_answer):
    sockets = await asyncio.gather(*(load.connect(url) for _ in range(count)))
    return [Connection(ws, on_answer) for ws in sockets]


async def measure_capacity(url, workload, workers, seconds):
    """Frames per second with every worker kept busy: 3 closed loops per
    worker, random renders, after a 2 s warm-up."""
    done = []
    waiters = {}

    def on_answer(record):
        if record["message"]["type"] == "frame":
            done.append(record["answered"])
        waiters.pop(id(record)).set_result(None)

    connections = await open_connections(url, 3 * workers, on_answer)
    start = time.monotonic()
    end = start + 2 + seconds

    async def loop(connection):
        while time.monotonic() < end:
            record, request = workload.draw()
            future = asyncio.get_running_loop().create_future()
            waiters[id(record)] = future
            await connection.send(record, request)
            await future

    try:
        await asyncio.gather(*(loop(c) for c in connections))
    finally:
        await asyncio.gather(*(c.close() for c in connections))
    counted = [t for t in done if start + 2 <= t <= end]
    return len(counted) / seconds


async def open_loop(url, workload, rate, args):
    """Poisson arrivals at `rate` per second for warm-up + seconds; every
    render's record (sent, answered, message, mask, size)."""
    records = []
    connections = await open_connections(url, args.connections, lambda record: None)
    arrivals = random.Random(args.seed + 1)
    start = time.monotonic()
    stop = start + args.warmup + args.seconds
    next_time = start
    try:
        while True:
            next_time += arrivals.expovariate(rate)
            if next_time >= stop:
                break
            delay = next_time - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
            record, request = workload.draw()
            idle = [c for c in connections if not c.pending]
            # Open loop: a render goes out even when no connection is idle.
            record["busy_connection"] = not idle
            connection = idle[0] if idle else min(connections, key=lambda c: len(c.pending))
            records.append(record)
            await connection.send(record, request)
        deadline = time.monotonic() + args.drain
        while any(c.pending for c in connections) and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
    finally:
        await asyncio.gather(*(c.close() for c in connections))
    return records, start + args.warmup, stop


def summarise(policy, records, window_start, window_end, workers):
    seconds = window_end - window_start
    inside = [r for r in records if window_start <= r["sent"] < window_end]
    frames = [r for r in inside if r.get("message", {}).get("type") == "frame"]
    latency = [(r["answered"] - r["sent"]) * 1000 for r in frames]
    arrived = [r for r in records if r.get("message", {}).get("type") == "frame"
               and window_start <= r["answered"] <= window_end]
    other = {}
    for r in inside:
        message = r.get("message")
        kind = "unanswered" if message is None else message.get("code", message["type"])
        if kind != "frame":
            other[kind] = other.get(kind, 0) + 1
    busy = [0.0] * workers
    frames_per_worker = [0] * workers
    for r in arrived:
        worker = r["message"]["worker"]
        if 0 <= worker < workers:
            busy[worker] += r["message"]["render_ms"] / 1000
            frames_per_worker[worker] += 1
    return {
        "policy": policy,
        "offered_per_s": len(inside) / seconds,
        "throughput_fps": len(arrived) / seconds,
        "frames": len(frames),
        "p50_ms": load.percentile(latency, 50),
        "p95_ms": load.percentile(latency, 95),
        "p99_ms": load.percentile(latency, 99),
        "mean_ms": sum(latency) / len(latency) if latency else math.nan,
        "queue_ms_p50": load.median([r["message"]["queue_ms"] for r in frames]),
        "render_ms_p50": load.median([r["message"]["render_ms"] for r in frames]),
        "dropped": other.pop("dropped", 0),
        "errors": sum(v for k, v in other.items()),
        "error_kinds": ";".join(f"{k}={v}" for k, v in sorted(other.items())),
        "sent_on_busy_connection": sum(1 for r in inside if r["busy_connection"]),
        "frames_per_worker": ";".join(map(str, frames_per_worker)),
        "render_busy_per_worker": ";".join(f"{b / seconds:.2f}" for b in busy),
    }


def table_error(costs, frames):
    """Median of measured / estimated render time over `frames`, with the cost
    table in `costs` (/api/costs), per worker, and its median |log| error.
    This re-models the table from its masks and first resolution exponent
    only (no cost settings, no piecewise law, no drift); dispatch_error()
    reads the estimate the server itself used."""
    ratios = []
    reference = costs["reference_pixels"]
    for r in frames:
        message = r["message"]
        worker = costs["workers"][message["worker"]]
        entries = {e["mask"]: e["mean_ms"] for e in worker["entries"]}
        estimate = entries.get(r["mask"], 0.0) * (
            (r["width"] * r["height"]) / reference) ** worker["resolution_exponent"]
        if estimate > 0 and message["render_ms"] > 0:
            ratios.append(message["render_ms"] / estimate)
    if not ratios:
        return math.nan, math.nan
    return load.median(ratios), load.median([abs(math.log(x)) for x in ratios])


def dispatch_error(frames):
    """The same from each frame's own estimate_ms: what the cost policy
    estimated when it queued the render (absent with the other policies)."""
    ratios = [r["message"]["render_ms"] / r["message"]["estimate_ms"] for r in frames
              if r["message"].get("estimate_ms", 0) > 0 and r["message"]["render_ms"] > 0]
    if not ratios:
        return math.nan, math.nan
    return load.median(ratios), load.median([abs(math.log(x)) for x in ratios])


def bootstrap_ratio(a, b, q, resamples=2000, seed=0):
    """A 90 % bootstrap interval of percentile q of `a` over that of `b`:
    with a few hundred frames a p95 rests on a few dozen, a p99 on a few."""
    import numpy
    if not a or not b:
        return math.nan, math.nan
    rng = numpy.random.default_rng(seed)
    a, b = numpy.asarray(a), numpy.asarray(b)
    ratios = [numpy.percentile(rng.choice(a, a.size), q) /
              numpy.percentile(rng.choice(b, b.size), q) for _ in range(resamples)]
    return float(numpy.percentile(ratios, 5)), float(numpy.percentile(ratios, 95))


def window_latencies(samples_csv):
    """Per policy, the end-to-end latencies (ms) of the frames in a
    --samples-out file (all renders sent after the warm-up are in it)."""
    latencies = {}
    with open(samples_csv, newline="") as f:
        for row in csv.DictReader(f):
            if row["answer"] == "frame" and row.get("in_window", "1") == "1":
                latencies.setdefault(row["policy"], []).append(float(row["latency_ms"]))
    return latencies


async def hello(url):
    ws = await load.connect(url)
    try:
        await ws.send(json.dumps({"type": "hello"}))
        return json.loads(await ws.recv())
    finally:
        await ws.close()


def run_policy(args, policy, rate):
    """Starts a server with `policy`, measures it; returns (summary, records,
    the arrival rate used, extra facts)."""
    cache = tempfile.mkdtemp(prefix="marion-mixed-costs-")
    extra = ["--workers", str(args.workers), "--balancer", policy,
             "--sample-views", str(args.sample_views), "--sample-repeats",
             str(args.sample_repeats), "--cost-cache-dir", cache, *args.server_args.split()]
    started = time.monotonic()
    process, url = load.start_server(args.server, extra)
    facts = {"startup_s": time.monotonic() - started}
    http = url.replace("ws://", "http://").rsplit("/ws", 1)[0]
    try:
        welcome = asyncio.run(hello(url))
        workload = Workload(welcome, args.sizes, args.quality, args.seed)
        facts["layers"] = workload.layers
        facts["devices"] = [w["device"] for w in load.get_json(http + "/api/status")["workers"]]
        start_costs = load.get_json(http + "/api/costs")
        facts["capacity_fps"] = asyncio.run(measure_capacity(
            url, Workload(welcome, args.sizes, args.quality, args.seed + 7), args.workers,
            args.capacity_seconds))
        if rate is None:
            rate = args.load * facts["capacity_fps"]
        print(f"{policy}: capacity {facts['capacity_fps']:.2f} frames/s, "
              f"arrivals {rate:.2f}/s for {args.warmup:g} + {args.seconds:g} s", file=sys.stderr)
        records, window_start, window_end = asyncio.run(open_loop(url, workload, rate, args))
        summary = summarise(policy, records, window_start, window_end, args.workers)
        summary["capacity_fps"] = facts["capacity_fps"]
        summary["rate_per_s"] = rate
        frames = [r for r in records if r.get("message", {}).get("type") == "frame"]
        if "entries" in start_costs["workers"][0]:
            facts["sampling"] = start_costs.get("sampling")
            ratio, error = table_error(start_costs, frames)
            summary["measured_over_estimate_p50"] = ratio
            summary["estimate_log_error_p50"] = error
            # Per size: a wrong resolution exponent shows as ratios that
            # differ between sizes.
            by_size = []
            for width, height in args.sizes:
                sized = [r for r in frames if (r["width"], r["height"]) == (width, height)]
                by_size.append(f"{width}x{height}={table_error(start_costs, sized)[0]:.2f}")
            summary["measured_over_estimate_by_size"] = ";".join(by_size)
            ratio, error = dispatch_error(frames)
            summary["measured_over_dispatch_estimate_p50"] = ratio
            summary["dispatch_estimate_log_error_p50"] = error
            end_costs = load.get_json(http + "/api/costs")
            ratio, error = table_error(end_costs, frames)
            summary["measured_over_refined_estimate_p50"] = ratio
            facts["costs_start"], facts["costs_end"] = start_costs, end_costs
        for r in records:
            r["policy"] = policy
            r["in_window"] = window_start <= r["sent"] < window_end
    finally:
        process.terminate()
        process.wait(timeout=120)
        shutil.rmtree(cache, ignore_errors=True)
    return summary, records, rate, facts


def main():
    args = parse_args()
    summaries, all_records, rate, devices = [], [], args.rate, None
    for policy in args.policies:
        summary, records, rate, facts = run_policy(args, policy, rate)
        summaries.append(summary)
        all_records += records
        devices = facts["devices"]
        print(f"{policy}: {summary['throughput_fps']:.2f} frames/s, p50 {summary['p50_ms']:.0f} "
              f"ms, p95 {summary['p95_ms']:.0f} ms, p99 {summary['p99_ms']:.0f} ms, "
              f"dropped {summary['dropped']}, errors {summary['errors']}"
              + (f" (table: measured / estimate {summary['measured_over_estimate_p50']:.2f})"
                 if "measured_over_estimate_p50" in summary else ""), file=sys.stderr)
    columns = ["policy", "capacity_fps", "rate_per_s", "offered_per_s", "throughput_fps",
               "frames", "p50_ms", "p95_ms", "p99_ms", "mean_ms", "queue_ms_p50",
               "render_ms_p50", "dropped", "errors", "error_kinds", "sent_on_busy_connection",
               "frames_per_worker", "render_busy_per_worker", "measured_over_estimate_p50",
               "estimate_log_error_p50", "measured_over_estimate_by_size",
               "measured_over_refined_estimate_p50"]
    if args.out:
        with open(args.out, "w", newline="") as out:
            writer = csv.DictWriter(out, fieldnames=columns, restval="")
            writer.writeheader()
            writer.writerows(summaries)
    if args.samples_out:
        with open(args.samples_out, "w", newline="") as out:
            writer = csv.writer(out)
            writer.writerow(["policy", "sent_s", "latency_ms", "answer", "worker", "mask",
                             "width", "height", "queue_ms", "render_ms", "in_window"])
            origin = min((r["sent"] for r in all_records), default=0)
            for r in all_records:
                m = r.get("message") or {}
                writer.writerow([r["policy"], f"{r['sent'] - origin:.4f}",
                                 f"{(r['answered'] - r['sent']) * 1000:.2f}" if m else "",
                                 m.get("code", m.get("type", "unanswered")), m.get("worker", ""),
                                 r["mask"], r["width"], r["height"], m.get("queue_ms", ""),
                                 m.get("render_ms", ""), int(r.get("in_window", True))])
    sizes = ",".join(f"{w}x{h}" for w, h in args.sizes)
    print(f"\n{args.workers} workers on {', '.join(sorted(set(devices or [])))}; sizes {sizes}; "
          f"uniformly random masks; Poisson arrivals at {rate:.2f}/s "
          f"({args.load:g} x the first server's capacity unless --rate); {args.seconds:g} s "
          f"measured after {args.warmup:g} s; {args.connections} connections\n")
    print(load.markdown(
        [(s["policy"], s["capacity_fps"], s["offered_per_s"], s["throughput_fps"], s["p50_ms"],
          s["p95_ms"], s["p99_ms"], s["queue_ms_p50"], s["render_ms_p50"], s["dropped"],
          s["errors"], s["frames_per_worker"]) for s in summaries],
        ["policy", "capacity frames/s", "offered /s", "frames/s", "p50 ms", "p95 ms", "p99 ms",
         "queue p50", "render p50", "dropped", "errors", "frames per worker"],
        [None, ".2f", ".2f", ".2f", ".0f", ".0f", ".0f", ".0f", ".0f", "d", "d", None]))
    by_policy = {s["policy"]: s for s in summaries}
    latencies = {}
    for r in all_records:
        if r["in_window"] and r.get("message", {}).get("type") == "frame":
            latencies.setdefault(r["policy"], []).append((r["answered"] - r["sent"]) * 1000)
    for other in ("round-robin", "least-queue"):
        if "cost" in by_policy and other in by_policy:
            c, o = by_policy["cost"], by_policy[other]
            low, high = bootstrap_ratio(latencies.get("cost"), latencies.get(other), 95)
            print(f"\ncost / {other}: p50 {c['p50_ms'] / o['p50_ms']:.3f}, "
                  f"p95 {c['p95_ms'] / o['p95_ms']:.3f} (90 % bootstrap interval "
                  f"{low:.2f}-{high:.2f}), p99 {c['p99_ms'] / o['p99_ms']:.3f}, "
                  f"throughput {c['throughput_fps'] / o['throughput_fps']:.3f}")
    if "cost" in by_policy and "measured_over_estimate_p50" in by_policy["cost"]:
        c = by_policy["cost"]
        print(f"\ncost table (start-up, --sample-views {args.sample_views} --sample-repeats "
              f"{args.sample_repeats}): measured render / estimate, median "
              f"{c['measured_over_estimate_p50']:.2f}, median |log error| "
              f"{c['estimate_log_error_p50']:.2f}, by size {c['measured_over_estimate_by_size']}; "
              f"after the run's refinement: "
              f"{c['measured_over_refined_estimate_p50']:.2f}")


if __name__ == "__main__":
    main()
