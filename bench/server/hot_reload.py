#!/usr/bin/python3
"""Hot reload in a running marion-server: the time from a file change to the
first frame with the new code, for a render-scene plugin (a new build copied
over the file, as a linker writes it) and for a shader, at several poll
intervals, next to what the watchers cost while nothing changes (the server's
CPU time over an idle window).

Each trial changes the file, then renders 160x90 frames back to back on the
open WebSocket until one shows the change (the background corner turns light
for the variant build of the cell's render scene, red for the changed
present shader); the latency is the change to that frame's arrival. Trials
alternate between the two builds (or shader texts), so every trial is a
real change.

    /usr/bin/python3 bench/server/hot_reload.py --server build/release/server/marion-server \\
        --scenes build/release/scenes --plugins build/release/tests/plugins \\
        --polls 0.05,0.1,0.5,1 --trials 5 --out bench/server/hot-reload-llvmpipe.csv

See bench/server/README.md ("Hot reload").
"""
import argparse
import asyncio
import csv
import io
import json
import os
import shutil
import statistics
import sys
import tempfile
import time

import numpy
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import load  # noqa: E402  (start_server, connect, receive_answer)

PROJECT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
PRESENT = os.path.join("composite", "present.frag")
ORIGINAL_LINE = "    outColour = finish(texelFetch(uColour, ivec2(gl_FragCoord.xy), 0));"
RED_LINE = "    outColour = vec4(1.0, 0.0, 0.0, 1.0);"


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", required=True)
    parser.add_argument("--scenes", required=True, help="the build's scenes/ folder")
    parser.add_argument("--plugins", required=True, help="the build's tests/plugins/ folder")
    parser.add_argument("--polls", default="0.05,0.1,0.5,1",
                        help="poll intervals in seconds (--watch-scenes and --watch-shaders)")
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--idle-seconds", type=float, default=10.0)
    parser.add_argument("--out", help="CSV of every trial")
    return parser.parse_args()


def cpu_seconds(pid):
    """User + system CPU time of a process, from /proc."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Connection:
    def __init__(self, ws):
        self.ws = ws
        self.next_id = 0

    async def frame(self):
        """The pixels of one 160x90 frame (schema pushes are skipped)."""
        self.next_id += 1
        await self.ws.send(json.dumps({"type": "render", "id": self.next_id,
                                       "width": 160, "height": 90}))
        while True:
            message, jpeg = await load.receive_answer(self.ws)
            if message["type"] == "frame" and message["id"] == self.next_id:
                return numpy.asarray(Image.open(io.BytesIO(jpeg)).convert("RGB"))
            if message["type"] == "error":
                raise RuntimeError(f"render failed: {message}")

    async def until(self, predicate, timeout=60.0):
        """Renders until a frame satisfies predicate; returns when it arrived."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            pixels = await self.frame()
            if predicate(pixels):
                return time.monotonic()
        raise RuntimeError("the change never reached a frame")


def corner(pixels):
    return pixels[:8, :8].reshape(-1, 3).mean(axis=0)


def write_in_place(path, data):
    with open(path, "wb") as out:
        out.write(data)
    return time.monotonic()


async def measure(args, poll, folder, writer):
    plugin = os.path.join(folder, "render.so")
    shaders = os.path.join(folder, "shaders")
    builds = []
    for source in (os.path.join(args.scenes, "marion-cell-render.so"),
                   os.path.join(args.plugins, "marion-cell-render-variant.so")):
        with open(source, "rb") as f:
            builds.append(f.read())
    write_in_place(plugin, builds[0])
    shutil.rmtree(shaders, ignore_errors=True)
    shutil.copytree(os.path.join(PROJECT, "shaders"), shaders)
    present = os.path.join(shaders, PRESENT)
    with open(present) as f:
        texts = [f.read()]
    texts.append(texts[0].replace(ORIGINAL_LINE, RED_LINE))

    process, url = load.start_server(args.server, [
        "--workers", "1", "--balancer", "least-queue", "--render-scene", plugin,
        "--shader-dir", shaders, "--watch-scenes", str(poll), "--watch-shaders", str(poll)])
    rows = []
    try:
        ws = await load.connect(url)
        connection = Connection(ws)
        await connection.frame()
        before = cpu_seconds(process.pid)
        await asyncio.sleep(args.idle_seconds)
        idle = (cpu_seconds(process.pid) - before) / args.idle_seconds

        light = lambda p: corner(p).mean() > 180  # noqa: E731
        dark = lambda p: corner(p).mean() < 80  # noqa: E731
        for trial in range(args.trials):
            to_variant = trial % 2 == 0
            changed = write_in_place(plugin, builds[1 if to_variant else 0])
            arrived = await connection.until(light if to_variant else dark)
            render = load.get_json(url.replace("ws://", "http://").replace("/ws", "/api/status"))[
                "scenes"]["render"]
            rows.append(("render_scene", trial, (arrived - changed) * 1000, render["load_ms"],
                         render["swap_ms"]))
        if args.trials % 2 == 1:  # back to the original build
            write_in_place(plugin, builds[0])
            await connection.until(dark)

        red = lambda p: corner(p)[0] > 240 and corner(p)[1] < 15  # noqa: E731
        for trial in range(args.trials):
            to_red = trial % 2 == 0
            # Shaders are saved whole and renamed, as an editor does.
            with open(present + ".tmp", "w") as out:
                out.write(texts[1 if to_red else 0])
            os.replace(present + ".tmp", present)
            changed = time.monotonic()
            arrived = await connection.until(red if to_red else dark)
            rows.append(("shader", trial, (arrived - changed) * 1000, None, None))
        await ws.close()
    finally:
        process.terminate()
        process.wait(timeout=60)
    for kind, trial, ms, load_ms, swap_ms in rows:
        writer.writerow({"poll_s": poll, "kind": kind, "trial": trial, "latency_ms": f"{ms:.1f}",
                         "load_ms": "" if load_ms is None else f"{load_ms:.1f}",
                         "swap_ms": "" if swap_ms is None else f"{swap_ms:.1f}",
                         "idle_cpu": f"{idle:.4f}"})
    summary = {}
    for kind in ("render_scene", "shader"):
        values = [ms for k, _, ms, _, _ in rows if k == kind]
        summary[kind] = (statistics.median(values), min(values), max(values))
    scene = [r for r in rows if r[0] == "render_scene"]
    summary["phases"] = (statistics.median(r[3] for r in scene),
                         statistics.median(r[4] for r in scene))
    return idle, summary


async def main():
    args = parse_args()
    polls = [float(p) for p in args.polls.split(",")]
    out = open(args.out, "w", newline="") if args.out else sys.stdout
    writer = csv.DictWriter(out, ["poll_s", "kind", "trial", "latency_ms", "load_ms", "swap_ms",
                                  "idle_cpu"])
    writer.writeheader()
    table = []
    with tempfile.TemporaryDirectory(prefix="marion-hot-reload-") as folder:
        for poll in polls:
            idle, summary = await measure(args, poll, folder, writer)
            table.append((poll, idle, summary))
    if args.out:
        out.close()
    print("| poll (s) | render scene: median (min-max) ms | of which load / swap (median ms) "
          "| shader: median (min-max) ms | idle server CPU |", file=sys.stderr)
    print("|---|---|---|---|---|", file=sys.stderr)
    for poll, idle, summary in table:
        cells = [f"{m:.0f} ({lo:.0f}-{hi:.0f})" for m, lo, hi in
                 (summary["render_scene"], summary["shader"])]
        phases = f"{summary['phases'][0]:.0f} / {summary['phases'][1]:.0f}"
        print(f"| {poll:g} | {cells[0]} | {phases} | {cells[1]} | {idle * 100:.2f} % |",
              file=sys.stderr)


if __name__ == "__main__":
    asyncio.run(main())
