#!/usr/bin/python3
"""Render jobs against interactive viewers (issue 27): the latency of
interactive frames with and without a story being rendered to video in the
background, at 1 and 4 viewers, and the job's throughput against
`marion-render --story` rendering the same story alone.

Viewers behave as people exploring a cell do: a burst of renders back to
back (a drag, 0.5 to 1.5 s), then a pause (looking, 0.3 to 2 s), each
viewer on its own seed. A job frame is submitted only in a pause of every
viewer's renders (250 ms without one) with a worker free, so what it costs
viewers is the wait behind the one job frame a burst may start into; what it
costs the job is the time it waits for pauses.

    /usr/bin/python3 bench/server/render_job.py --server build/release/server/marion-server \\
        --render build/release/tools/marion-render --clients 1,4 --seconds 30 \\
        --out bench/server/render-job-llvmpipe.csv

See bench/README.md ("Render jobs").
"""
import argparse
import asyncio
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import load  # noqa: E402  (start_server, connect, receive_answer, orbit_camera, percentile)

TOKEN = "render-job-bench"
PRESETS = [
    {"name": "wide", "camera": {"eye": [0, -34, 12], "target": [0, 0, 0], "up": [0, 0, 1]},
     "parameters": {}},
    {"name": "side", "camera": {"eye": [30, 0, 6], "target": [0, 0, 0], "up": [0, 0, 1]},
     "parameters": {"membrane.visible": False}},
]
STORY = {"name": "bench", "steps": [{"preset": "wide", "hold": 1.0},
                                    {"preset": "side", "transition": 4.0, "hold": 1.0}]}


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", required=True)
    parser.add_argument("--render", required=True, help="the marion-render binary")
    parser.add_argument("--clients", default="1,4")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--size", type=load.parse_size, default=(640, 360))
    parser.add_argument("--job-size", type=load.parse_size, default=(1280, 720))
    parser.add_argument("--job-fps", type=float, default=24.0)
    parser.add_argument("--out")
    return parser.parse_args()


def call(http, method, path, body=None):
    request = urllib.request.Request(
        http + path, method=method, data=None if body is None else json.dumps(body).encode(),
        headers={"Authorization": f"Bearer {TOKEN}", "Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=60) as answer:
        return json.loads(answer.read() or b"null")


async def viewer(url, index, width, height, latencies, measure_from, end):
    rng = random.Random(index)
    ws = await load.connect(url)
    await ws.send(json.dumps({"type": "hello"}))
    welcome, _ = await load.receive_answer(ws)
    sent = 0
    try:
        while time.monotonic() < end:
            burst_end = time.monotonic() + rng.uniform(0.5, 1.5)
            while time.monotonic() < min(burst_end, end):
                camera = load.orbit_camera(welcome, index + 0.02 * sent)
                started = time.monotonic()
                await ws.send(json.dumps({"type": "render", "id": sent, "width": width,
                                          "height": height, "camera": camera}))
                message, _ = await load.receive_answer(ws)
                sent += 1
                if message["type"] == "frame" and started >= measure_from:
                    latencies.append((time.monotonic() - started) * 1000)
            await asyncio.sleep(rng.uniform(0.3, 2.0))
    finally:
        await ws.close()


async def viewers(url, clients, width, height, seconds):
    latencies = []
    start = time.monotonic()
    await asyncio.gather(*(viewer(url, i, width, height, latencies, start + 2.0,
                                  start + 2.0 + seconds) for i in range(clients)))
    return latencies


def job_fps(http, job):
    state = call(http, "GET", f"/api/render-jobs/{job}")
    return state["frames_done"], state


def main():
    args = parse_args()
    folder = tempfile.mkdtemp(prefix="marion-bench-presets-")
    for item in PRESETS + [STORY]:
        with open(os.path.join(folder, item["name"] + ".json"), "w") as out:
            json.dump(item, out)
    os.environ["MARION_AUTHOR_TOKEN"] = TOKEN
    process, url = load.start_server(args.server, ["--presets", folder, "--frame-cache-mb", "0",
                                                   "--max-render-rate", "1000"])
    http = url.replace("ws://", "http://").rsplit("/ws", 1)[0]
    rows = []
    try:
        width, height = args.size
        job_w, job_h = args.job_size
        for clients in [int(c) for c in args.clients.split(",")]:
            base = asyncio.run(viewers(url, clients, width, height, args.seconds))
            job = call(http, "POST", "/api/render-jobs", {"story": "bench", "width": job_w,
                                                          "height": job_h, "fps": args.job_fps})
            before = time.monotonic()
            with_job = asyncio.run(viewers(url, clients, width, height, args.seconds))
            done, state = job_fps(http, job["id"])
            elapsed = time.monotonic() - before
            call(http, "DELETE", f"/api/render-jobs/{job['id']}")
            row = {"clients": clients, "size": f"{width}x{height}",
                   "p50_ms": load.percentile(base, 50), "p95_ms": load.percentile(base, 95),
                   "p50_job_ms": load.percentile(with_job, 50),
                   "p95_job_ms": load.percentile(with_job, 95),
                   "frames": len(base), "frames_job": len(with_job),
                   "job_frames_per_s": done / elapsed, "job_state": state["state"]}
            row["p95_ratio"] = row["p95_job_ms"] / row["p95_ms"]
            rows.append(row)
            print(json.dumps(row), flush=True)
        # The job alone, then marion-render --story on the same story.
        job = call(http, "POST", "/api/render-jobs", {"story": "bench", "width": job_w,
                                                      "height": job_h, "fps": args.job_fps})
        while True:
            state = call(http, "GET", f"/api/render-jobs/{job['id']}")
            if state["state"] in ("done", "failed"):
                break
            time.sleep(0.2)
        alone = state["render_fps"]
    finally:
        process.terminate()
        process.wait()
    # marion-render's start (processing the cell, the context) is timed
    # with a one-frame story and taken off: frames per second of rendering.
    with open(os.path.join(folder, "still.json"), "w") as still:
        json.dump({"name": "still", "steps": [{"preset": "wide"}]}, still)

    def render_seconds(story):
        out = tempfile.mkdtemp(prefix="marion-bench-story-")
        started = time.monotonic()
        subprocess.run([args.render, "--story", os.path.join(folder, story), "--fps",
                        str(args.job_fps), "--width", str(job_w), "--height", str(job_h),
                        "--out", out, "--format", "jpg"], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        shutil.rmtree(out, ignore_errors=True)
        return time.monotonic() - started

    cli = (state["frames"] - 1) / (render_seconds("bench.json") - render_seconds("still.json"))
    shutil.rmtree(folder, ignore_errors=True)
    print(json.dumps({"job_alone_frames_per_s": alone, "marion_render_frames_per_s": cli,
                      "ratio": alone / cli}), flush=True)
    if args.out:
        for row in rows:
            row.update({"job_alone_frames_per_s": alone, "marion_render_frames_per_s": cli})
        load.write_csv(args.out, rows)


if __name__ == "__main__":
    main()
