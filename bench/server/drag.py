#!/usr/bin/python3
"""The announcement peak with dragging (paper §7, the smart cache): --clients
people arrive within --spread seconds and each drags the camera: a random
walk of --steps views within --radius degrees of the framing camera, one
render at a time, the next sent as soon as the last has an answer to show
(a reprojected frame counts: the exact one it stands for is then replaced).
After the walk the view rests and the client waits for its exact frame.

Frames/s served, round trip to the first answer (p50/p95/p99), time to the
exact frame at rest, renders, and the share of reprojected answers with
their mean PSNR against the exact render of the same request (a sample,
rendered after the peak), with --reproject off, busy and always, side by
side in one run on one machine; with --deadline-ms D also the same three
with the deadline. One server at a time, one worker, the cost balancer (its
table timed once and read back by the next servers).

    /usr/bin/python3 bench/server/drag.py --server build/release/server/marion-server \\
        --clients 500 --steps 4 --size 480x270 --deadline-ms 200 \\
        --out bench/server/drag-llvmpipe.csv

See bench/README.md ("Dragging peak").
"""
import argparse
import asyncio
import collections
import io
import json
import math
import os
import random
import resource
import sys
import tempfile
import time

import numpy
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import load  # noqa: E402  (start_server, connect, receive_answer, percentile, get_json)

PSNR_SAMPLES = 30


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", required=True, help="the marion-server binary")
    parser.add_argument("--clients", type=int, default=500, help="at most 1000")
    parser.add_argument("--spread", type=float, default=3.0,
                        help="seconds over which the clients arrive (uniformly at random)")
    parser.add_argument("--steps", type=int, default=4, help="views each client drags through")
    parser.add_argument("--radius", type=float, default=5.0,
                        help="degrees from the framing camera the walks stay within")
    parser.add_argument("--size", type=load.parse_size, default=(480, 270))
    parser.add_argument("--deadline-ms", type=float,
                        help="also run the three policies with this --deadline-ms")
    parser.add_argument("--policies", default="off,busy,always")
    parser.add_argument("--server-args", default="", help="more options for every server")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", help="write the rows as CSV here")
    return parser.parse_args()


def turned(camera, azimuth, elevation):
    """`camera` orbited about its target: `azimuth` degrees about the
    vertical axis, `elevation` degrees up."""
    eye, target = camera["eye"], camera["target"]
    d = [e - t for e, t in zip(eye, target)]
    r = math.sqrt(sum(v * v for v in d))
    theta = math.atan2(d[1], d[0]) + math.radians(azimuth)
    phi = math.asin(max(-1.0, min(1.0, d[2] / r))) + math.radians(elevation)
    phi = max(-1.4, min(1.4, phi))
    return {"eye": [target[0] + r * math.cos(phi) * math.cos(theta),
                    target[1] + r * math.cos(phi) * math.sin(theta),
                    target[2] + r * math.sin(phi)],
            "target": target, "up": camera.get("up", [0, 0, 1]), "fov_deg": camera["fov_deg"]}


def walk(rng, steps, radius):
    """(azimuth, elevation) in degrees: a random walk of steps of about a
    degree from (0, 0), kept within `radius`."""
    a = e = 0.0
    views = [(a, e)]
    for _ in range(steps - 1):
        while True:
            na, ne = a + rng.uniform(-1.5, 1.5), e + rng.uniform(-1.0, 1.0)
            if math.hypot(na, ne) <= radius:
                break
        a, e = na, ne
        views.append((a, e))
    return views


class Peak:
    def __init__(self):
        self.first_ms = []      # round trip to each render's first answer that is a frame
        self.rest_ms = []       # from the last view's render to its exact frame
        self.kinds = collections.Counter()
        self.samples = []       # (camera, jpeg) of reprojected answers, a reservoir
        self.seen = 0           # reprojected answers offered to the reservoir
        self.frames = 0
        self.last = 0.0


async def one_client(url, delay, views, framing, width, height, peak, rng):
    await asyncio.sleep(delay)
    ws = await load.connect(url)
    try:
        next_id = 1
        for index, (azimuth, elevation) in enumerate(views):
            camera = turned(framing, azimuth, elevation)
            id = next_id
            next_id += 1
            sent = time.perf_counter()
            await ws.send(json.dumps({"type": "render", "id": id, "width": width,
                                      "height": height, "camera": camera}))
            resting = index == len(views) - 1
            first = True
            while True:
                message, jpeg = await load.receive_answer(ws)
                if message.get("id") != id:
                    continue  # an older render's exact frame or "dropped"
                if message["type"] != "frame":
                    peak.kinds[message.get("code", message["type"])] += 1
                    await asyncio.sleep(0.1)
                    break
                kind = message.get("cache", "-")
                now = time.perf_counter()
                if first:
                    first = False
                    peak.kinds[kind] += 1
                    peak.frames += 1
                    peak.first_ms.append((now - sent) * 1000)
                    peak.last = max(peak.last, now)
                    if kind == "reprojected":
                        peak.seen += 1
                        if len(peak.samples) < PSNR_SAMPLES:
                            peak.samples.append((camera, jpeg))
                        elif (j := rng.randrange(peak.seen)) < PSNR_SAMPLES:
                            peak.samples[j] = (camera, jpeg)
                if kind != "reprojected":
                    if resting:
                        peak.rest_ms.append((now - sent) * 1000)
                    break
                if not resting:
                    break  # the next view replaces the exact frame
    finally:
        await ws.close()


def counters(http):
    """The server's warp and deadline counters (/metrics)."""
    import urllib.request
    with urllib.request.urlopen(http + "/metrics", timeout=30) as answer:
        text = answer.read().decode()
    values = {}
    for line in text.splitlines():
        name, _, value = line.rpartition(" ")
        if name in ("marion_reproject_refused_total", "marion_reproject_skipped_total",
                    "marion_deadline_degraded_total", 'marion_deadline_frames_total{outcome="met"}',
                    'marion_deadline_frames_total{outcome="missed"}'):
            values[name.removeprefix("marion_").replace('{outcome="', "_").rstrip('"}')] = \
                float(value)
    met, missed = values.get("deadline_frames_total_met", 0), values.get(
        "deadline_frames_total_missed", 0)
    values["deadline_met_share"] = met / (met + missed) if met + missed else math.nan
    return values


def pixels(jpeg):
    return numpy.asarray(Image.open(io.BytesIO(jpeg)).convert("RGB"), dtype=numpy.float64)


def psnr(a, b):
    error = numpy.mean((a - b) ** 2)
    return 10 * math.log10(255 ** 2 / max(error, 1e-12))


async def exact_psnr(url, samples, width, height):
    """Mean PSNR of the reprojected samples against the exact frames of their
    cameras, rendered now."""
    if not samples:
        return math.nan
    ws = await load.connect(url)
    values = []
    try:
        for id, (camera, jpeg) in enumerate(samples, 1):
            await ws.send(json.dumps({"type": "render", "id": id, "width": width,
                                      "height": height, "camera": camera}))
            while True:
                message, exact = await load.receive_answer(ws)
                if message.get("id") == id and message.get("cache") != "reprojected":
                    break
            if message["type"] == "frame":
                values.append(psnr(pixels(exact), pixels(jpeg)))
    finally:
        await ws.close()
    return float(numpy.mean(values)) if values else math.nan


async def drag(url, args, framing):
    width, height = args.size
    rng = random.Random(args.seed)
    delays = sorted(rng.uniform(0, args.spread) for _ in range(args.clients))
    walks = [walk(rng, args.steps, args.radius) for _ in delays]
    peak = Peak()
    http = url.replace("ws://", "http://").removesuffix("/ws")

    def frames():
        return sum(w["frames"] for w in load.get_json(http + "/api/status")["workers"])

    before = frames()
    began = time.perf_counter()
    await asyncio.gather(*(one_client(url, d, w, framing, width, height, peak,
                                      random.Random(n))
                           for n, (d, w) in enumerate(zip(delays, walks))))
    ended = time.perf_counter()
    renders = frames() - before
    metrics = counters(http)
    quality = await exact_psnr(url, peak.samples, width, height)
    answers = sum(peak.kinds.values())
    return {
        "clients": args.clients,
        "steps": args.steps,
        "size": f"{width}x{height}",
        "renders_asked": args.clients * args.steps,
        "frames": peak.frames,
        "renders": renders,
        "served_fps": peak.frames / (peak.last - began) if peak.frames else 0.0,
        "first_p50_ms": load.percentile(peak.first_ms, 50),
        "first_p95_ms": load.percentile(peak.first_ms, 95),
        "first_p99_ms": load.percentile(peak.first_ms, 99),
        "rest_p50_ms": load.percentile(peak.rest_ms, 50),
        "rest_p95_ms": load.percentile(peak.rest_ms, 95),
        "reprojected_share": peak.kinds["reprojected"] / answers if answers else 0.0,
        "reprojected_psnr_db": quality,
        "wall_s": ended - began,
        "answers": ";".join(f"{k}={v}" for k, v in sorted(peak.kinds.items())),
        **metrics,
    }


def run(args, policy, deadline, costs):
    extra = ["--workers", "1", "--balancer", "cost", "--cost-settings", "off",
             "--sample-views", "1", "--sample-repeats", "1", "--cost-cache-dir", costs,
             "--frame-cache-mb", "256", "--reproject", policy, *args.server_args.split()]
    if deadline:
        extra += ["--deadline-ms", str(deadline)]
    process, url = load.start_server(args.server, extra)
    try:
        async def welcome():
            ws = await load.connect(url)
            await ws.send(json.dumps({"type": "hello"}))
            message, _ = await load.receive_answer(ws)
            # One frame first, so every run starts with warm shaders; another
            # view, so the cache does not hold the peak's frames.
            await ws.send(json.dumps({"type": "render", "id": 1, "width": 64, "height": 36}))
            await load.receive_answer(ws)
            await ws.close()
            return message["camera"]
        framing = asyncio.run(welcome())
        return asyncio.run(drag(url, args, framing))
    finally:
        process.terminate()
        process.wait(timeout=60)


def main():
    args = parse_args()
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, max(soft, 4 * args.clients + 256)), hard))
    rows = []
    policies = args.policies.split(",")
    with tempfile.TemporaryDirectory(prefix="marion-drag-costs-") as costs:
        for deadline in [None] + ([args.deadline_ms] if args.deadline_ms else []):
            for policy in policies:
                row = run(args, policy, deadline, costs)
                rows.append({"reproject": policy, "deadline_ms": deadline or "", **row})
                print(f"--reproject {policy}, deadline {deadline}: {row}", file=sys.stderr)
    print(load.markdown(
        [[r["reproject"], r["deadline_ms"] or "-", r["frames"], r["renders"], r["served_fps"],
          r["first_p50_ms"], r["first_p95_ms"], r["first_p99_ms"], r["rest_p95_ms"],
          100 * r["reprojected_share"], r["reprojected_psnr_db"], r["answers"]] for r in rows],
        ["--reproject", "deadline", "frames", "renders", "frames/s", "p50 ms", "p95 ms",
         "p99 ms", "at rest p95 ms", "reprojected %", "PSNR dB", "answers"],
        [None, None, "d", "d", ".1f", ".0f", ".0f", ".0f", ".0f", ".0f", ".1f", None]))
    if args.out:
        load.write_csv(args.out, rows)


if __name__ == "__main__":
    main()
