#!/usr/bin/python3
"""CPU per session, JPEG against H.264 (bench/README.md, "H.264 beside
JPEG"): one client drags (the web client's "low" preset, a new view every
frame, one render in flight) at each size with each codec, for --seconds
each, against one marion-server; the server process's CPU time (user +
system, /proc) per frame, and of it the encode stage's (marion_encode_seconds:
the JPEG, or the H.264 unit, each on one thread). On llvmpipe the render is
CPU time too, most of it; on a GPU what stays on the CPU is the encode and
the rest, so the last column is what a session dragging at 30 frames/s costs
a GPU node's cores for its codec.

    /usr/bin/python3 bench/codec/session_cpu.py --server build/release/server/marion-server \\
        --out bench/codec/results/session-cpu-llvmpipe.csv
"""
import argparse
import asyncio
import json
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "server"))
import load  # noqa: E402  (start_server, connect, receive_answer, orbit_camera, markdown)

TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid):
    """User + system time of process `pid` (all its threads)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) * TICK_S


async def drag(url, http, pid, welcome, codec, width, height, seconds):
    ws = await load.connect(url)
    await ws.send(json.dumps({"type": "hello", "codecs": [codec]}))
    chosen = json.loads(await ws.recv()).get("codec")
    if chosen != codec:
        raise SystemExit(f"asked for {codec}, the server chose {chosen}")
    angle = 0.0
    frames = 0
    received = 0

    async def one():
        nonlocal angle, frames, received
        angle += 0.01  # about half a degree: a finger's move between two frames
        await ws.send(json.dumps({"type": "render", "id": frames + 1, "width": width,
                                  "height": height, "preset": "low",
                                  "camera": load.orbit_camera(welcome, angle)}))
        while True:
            message, picture = await load.receive_answer(ws)
            if message["type"] == "frame":
                frames += 1
                received += len(picture)
                return
            if message["type"] == "error":
                raise SystemExit(f"render failed: {message}")

    for _ in range(3):  # warm-up: the first H.264 frame is an IDR
        await one()
    frames = received = 0
    encode_before = load.metric(http, "marion_encode_seconds_sum")
    cpu_before = cpu_seconds(pid)
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        await one()
    elapsed = time.perf_counter() - start
    cpu = cpu_seconds(pid) - cpu_before
    await ws.close()
    encode = settled_growth(http, "marion_encode_seconds_sum", encode_before)
    return {"size": f"{width}x{height}", "codec": codec, "frames": frames,
            "fps": frames / elapsed, "bytes_per_frame": received / max(frames, 1),
            "cpu_ms_per_frame": cpu * 1000 / max(frames, 1),
            "cpu_cores": cpu / elapsed,
            "encode_ms_per_frame": encode * 1000 / max(frames, 1),
            "encode_cores_at_30fps": encode / max(frames, 1) * 30}


def settled_growth(http, name, before):
    """The metric's growth over the run (the last frame's sample lands just
    after its answer is sent)."""
    time.sleep(0.2)
    return load.metric(http, name) - before


async def run(url, args, pid):
    http = url.replace("ws://", "http://").removesuffix("/ws")
    welcome = await load.welcome(url)
    rows = []
    for width, height in args.sizes:
        for codec in ("jpeg", "h264"):
            row = await drag(url, http, pid, welcome, codec, width, height, args.seconds)
            print(row, file=sys.stderr)
            rows.append(row)
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", required=True)
    parser.add_argument("--sizes", type=lambda s: [load.parse_size(v) for v in s.split(",")],
                        default=[(640, 360), (1280, 720), (1920, 1080)])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--server-args", default="")
    parser.add_argument("--out")
    args = parser.parse_args()
    process, url = load.start_server(
        args.server, ["--workers", "1", "--balancer", "least-queue", "--frame-cache-mb", "0",
                      "--max-render-rate", "1000", *args.server_args.split()])
    try:
        rows = asyncio.run(run(url, args, process.pid))
    finally:
        process.terminate()
        process.wait(timeout=60)
    print(load.markdown(
        [[r["size"], r["codec"], r["fps"], r["bytes_per_frame"] / 1024, r["cpu_ms_per_frame"],
          r["cpu_cores"], r["encode_ms_per_frame"], r["encode_cores_at_30fps"]] for r in rows],
        ["size", "codec", "frames/s", "KiB a frame", "server CPU ms a frame", "server cores",
         "encode ms a frame", "encode cores at 30 frames/s"],
        [None, None, ".1f", ".1f", ".1f", ".2f", ".2f", ".3f"]))
    if args.out:
        load.write_csv(args.out, rows)


if __name__ == "__main__":
    main()
