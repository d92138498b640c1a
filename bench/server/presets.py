#!/usr/bin/python3
"""What the web client's adaptive quality buys: the end-to-end time and the
bytes of a frame at each quality preset, at the sizes a desktop window and
a phone ask for (CSS size x devicePixelRatio), against the same frames at
full quality (no preset).

The web client asks for `low` while the user drags and for `high` (its full
quality) 300 ms after the last input (web-client/README.md). One client, one
render at a time, the camera moving along an orbit so that no two frames are
alike; medians of --frames renders per point after one warm-up render.

    /usr/bin/python3 bench/server/presets.py --server build/release/server/marion-server \\
        --sizes 1280x720,1170x2532 --frames 8 --out bench/server/presets-llvmpipe.csv

See bench/server/README.md ("Adaptive quality").
"""
import argparse
import asyncio
import csv
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import load  # noqa: E402  (start_server, connect, receive_answer, orbit_camera, parse_size)

PRESETS = [None, "high", "medium", "low"]


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", required=True)
    parser.add_argument("--sizes", default="1280x720,1170x2532")
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--out", help="CSV of the medians")
    return parser.parse_args()


async def measure(url, welcome, width, height, preset, frames):
    ws = await load.connect(url)
    rows = []
    try:
        for i in range(frames + 1):
            message = {"type": "render", "id": i + 1, "width": width, "height": height,
                       "camera": load.orbit_camera(welcome, 0.15 * i)}
            if preset:
                message["preset"] = preset
            sent = time.perf_counter()
            await ws.send(json.dumps(message))
            answer, jpeg = await load.receive_answer(ws)
            if answer["type"] != "frame":
                raise RuntimeError(f"render failed: {answer}")
            if i > 0:  # the first is the warm-up
                rows.append(((time.perf_counter() - sent) * 1000, answer["render_ms"],
                             answer["encode_ms"], len(jpeg)))
    finally:
        await ws.close()
    return [statistics.median(column) for column in zip(*rows)]


async def main():
    args = parse_args()
    process, url = load.start_server(args.server, ["--workers", "1", "--balancer", "least-queue"])
    try:
        ws = await load.connect(url)
        await ws.send(json.dumps({"type": "hello"}))
        welcome = json.loads(await ws.recv())
        await ws.close()
        results = []
        for size in args.sizes.split(","):
            width, height = load.parse_size(size)
            full = None
            for preset in PRESETS:
                e2e, render, encode, size_bytes = await measure(url, welcome, width, height,
                                                                preset, args.frames)
                if preset is None:
                    full = e2e
                results.append({"size": f"{width}x{height}", "preset": preset or "(none)",
                                "end_to_end_ms": round(e2e, 1), "render_ms": round(render, 1),
                                "encode_ms": round(encode, 1), "kilobytes": round(size_bytes / 1024, 1),
                                "speed_up": round(full / e2e, 2)})
    finally:
        process.terminate()
        process.wait(timeout=60)
    if args.out:
        with open(args.out, "w", newline="") as out:
            writer = csv.DictWriter(out, list(results[0]))
            writer.writeheader()
            writer.writerows(results)
    print("| size | preset | end to end (ms) | render (ms) | encode (ms) | JPEG (kB) | speed-up |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for r in results:
        print(f"| {r['size']} | {r['preset']} | {r['end_to_end_ms']:.0f} | {r['render_ms']:.0f} "
              f"| {r['encode_ms']:.1f} | {r['kilobytes']:.0f} | {r['speed_up']:.2f} |")


if __name__ == "__main__":
    asyncio.run(main())
