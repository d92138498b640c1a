#!/usr/bin/python3
"""How well the cost table predicts frame times when requests change effect
settings, and what that accuracy costs at start-up: marion-server with
--cost-settings on (the table also times effects, blur radii, contour widths,
sphere radii and volume steps) against --cost-settings off (visibility masks
and sizes only), side by side in one run, on the same seeded sequence of
requests.

For each mode the script starts its own server (--balancer cost, one worker,
a fresh cost-table folder so the table is sampled), reads the sampling report
from /api/costs, then sends --frames renders one after another on one
connection, each with a random visibility mask, a random size from --sizes
and random values of the settings below, and compares each frame's
`estimate_ms` (what the table estimated when the render was queued) with its
`render_ms`. Both modes refine the table online from every frame.

    /usr/bin/python3 bench/balancer/estimate_accuracy.py \
        --server build/release/server/marion-server --frames 150 \
        --out bench/balancer/estimates-llvmpipe.csv

Error is |log(render / estimate)|: 0.1 is about 10 % off either way.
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

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "server"))
import load  # noqa: E402  (bench/server/load.py: server start-up, WebSocket helpers)

MODES = ("on", "off")


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", required=True, help="the marion-server binary")
    parser.add_argument("--server-args", default="", help="more options for every server")
    parser.add_argument("--modes", default="on,off",
                        help="--cost-settings values, in order (default on,off)")
    parser.add_argument("--frames", type=int, default=150, help="renders per mode (default 150)")
    parser.add_argument("--sizes", default="320x180,640x360",
                        help="comma-separated WIDTHxHEIGHT, drawn uniformly "
                             "(default 320x180,640x360)")
    parser.add_argument("--sample-views", type=int, default=2,
                        help="cost table: viewpoints per mask (default 2, the server's)")
    parser.add_argument("--sample-repeats", type=int, default=2,
                        help="cost table: repetitions per viewpoint (default 2, the server's)")
    parser.add_argument("--skip", type=int, default=10,
                        help="first frames of each mode left out of the summary (default 10)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", help="write the per-mode summary as CSV here")
    parser.add_argument("--samples-out", help="write every frame (CSV) here")
    args = parser.parse_args()
    args.modes = [m for m in args.modes.split(",") if m]
    for mode in args.modes:
        if mode not in MODES:
            parser.error(f"--modes: {mode!r} is not on or off")
    args.sizes = [load.parse_size(s) for s in args.sizes.split(",") if s]
    if args.frames <= args.skip:
        parser.error("--frames must be more than --skip")
    return args


def random_params(rng, layers):
    """A random visibility mask and random values of the settings that change
    frame time, by layer kind; the mask as an integer too."""
    params, mask = {}, 0
    for i, layer in enumerate(layers):
        name, kind = layer["name"], layer["kind"]
        visible = rng.random() < 0.5
        params[f"{name}.visible"] = visible
        mask |= int(visible) << i
        if kind == "surface":
            params[f"{name}.contour_width"] = rng.choice([0.0, 1.5, 4.0, 8.0])
            params[f"{name}.halo_width"] = rng.choice([0.0, 0.0, 4.0, 8.0, 16.0])
        elif kind == "fibres":
            params[f"{name}.blur_radius"] = rng.choice([0.0, 3.0, 6.0, 12.0, 32.0])
            params[f"{name}.sphere_radius_um"] = rng.choice([0.06, 0.15, 0.3, 0.6])
        elif kind == "volume":
            params[f"{name}.step_um"] = rng.choice([0.05, 0.1, 0.2, 0.4])
    params["effects.ambient_occlusion"] = rng.choice([0.0, 0.6])
    params["effects.ao_samples"] = rng.choice([4, 8, 16, 32, 64])
    params["effects.depth_of_field"] = rng.choice([0.0, 0.5])
    params["effects.dof_samples"] = rng.choice([4, 8, 16, 32, 64])
    params["effects.fog"] = rng.choice([0.0, 0.3])
    return params, mask


async def run_frames(url, args):
    ws = await load.connect(url)
    try:
        await ws.send(json.dumps({"type": "hello"}))
        welcome, _ = await load.receive_answer(ws)
        rng = random.Random(args.seed)
        frames = []
        for i in range(args.frames):
            width, height = rng.choice(args.sizes)
            params, mask = random_params(rng, welcome["layers"])
            camera = load.orbit_camera(welcome, rng.uniform(0, 2 * math.pi))
            await ws.send(json.dumps({"type": "render", "id": i, "width": width,
                                      "height": height, "camera": camera, "params": params}))
            message, _ = await load.receive_answer(ws)
            if message["type"] != "frame":
                raise SystemExit(f"render {i}: {message}")
            frames.append({"index": i, "width": width, "height": height, "mask": mask,
                           "params": params, "render_ms": message["render_ms"],
                           "estimate_ms": message["estimate_ms"]})
        return frames
    finally:
        await ws.close()


def run_mode(args, mode):
    cache = tempfile.mkdtemp(prefix="marion-estimates-")
    extra = ["--workers", "1", "--balancer", "cost", "--cost-settings", mode,
             "--cost-cache-dir", cache, "--sample-views", str(args.sample_views),
             "--sample-repeats", str(args.sample_repeats), *args.server_args.split()]
    process, url = load.start_server(args.server, extra)
    try:
        http = url.replace("ws://", "http://").rsplit("/ws", 1)[0]
        costs = load.get_json(http + "/api/costs")
        frames = asyncio.run(run_frames(url, args))
    finally:
        process.terminate()
        process.wait(timeout=60)
        shutil.rmtree(cache, ignore_errors=True)
    return costs, frames


def error(frame):
    render, estimate = frame["render_ms"], frame["estimate_ms"]
    if render <= 0 or estimate <= 0:
        return math.inf
    return abs(math.log(render / estimate))


def summarise(mode, costs, frames, skip):
    errors = sorted(error(f) for f in frames[skip:])
    sampling = costs["sampling"]
    return {
        "cost_settings": mode,
        "settings": len(costs.get("settings", [])),
        "sampling_s": round(sampling["seconds"], 2),
        "setting_s": round(sampling.get("setting_seconds", 0.0), 2),
        "sampling_renders": sampling["renders"],
        "frames": len(errors),
        "median_error": round(load.median(errors), 3),
        "p90_error": round(load.percentile(errors, 90), 3),
        "within_25pct": round(sum(e <= math.log(1.25) for e in errors) / len(errors), 3),
        "median_render_ms": round(load.median([f["render_ms"] for f in frames[skip:]]), 1),
    }


def main():
    args = parse_args()
    rows, samples = [], []
    for mode in args.modes:
        print(f"--cost-settings {mode}: sampling the table and rendering {args.frames} frames",
              file=sys.stderr)
        costs, frames = run_mode(args, mode)
        rows.append(summarise(mode, costs, frames, args.skip))
        for f in frames:
            samples.append({"cost_settings": mode, "index": f["index"], "width": f["width"],
                            "height": f["height"], "mask": f["mask"],
                            "render_ms": f["render_ms"], "estimate_ms": f["estimate_ms"],
                            "params": json.dumps(f["params"], sort_keys=True)})
    columns = list(rows[0].keys())
    print("| " + " | ".join(columns) + " |")
    print("|" + "|".join("---" if c == "cost_settings" else "---:" for c in columns) + "|")
    for row in rows:
        print("| " + " | ".join(str(row[c]) for c in columns) + " |")
    if len(rows) == 2 and rows[1]["median_error"] > 0:
        print(f"\nmedian error {rows[0]['cost_settings']} / {rows[1]['cost_settings']}: "
              f"{rows[0]['median_error'] / rows[1]['median_error']:.2f}; sampling time "
              f"{rows[0]['sampling_s'] / max(rows[1]['sampling_s'], 1e-9):.2f}x")
    for path, table in ((args.out, rows), (args.samples_out, samples)):
        if path and table:
            with open(path, "w", newline="") as out:
                writer = csv.DictWriter(out, fieldnames=list(table[0].keys()))
                writer.writeheader()
                writer.writerows(table)


if __name__ == "__main__":
    main()
