#!/usr/bin/python3
"""Guided tours for many viewers (paper §7): one presenter renders an orbit of
the cell, one render at a time, for --seconds while 0, 1, 10 and 100 viewers
watch, taking JPEG or the tour's H.264 stream (--viewer-codecs). The server's renders per second should not depend on the number of
viewers (each frame is rendered once for all of them); what viewers receive
per second, and the frames slow viewers skip, show the cost of sending.
Viewers and presenter run in this one Python process, on the same machine as
the server: at 100 viewers their reading competes with the render for the
CPU, which is part of what is measured here.

    /usr/bin/python3 bench/server/tour.py --server build/release/server/marion-server \\
        --viewers 0,1,10,100 --viewer-codecs jpeg,h264 --seconds 10 \\
        --out bench/server/tour-llvmpipe.csv

See bench/server/README.md ("Guided tours").
"""
import argparse
import asyncio
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import load  # noqa: E402  (start_server, connect, receive_answer, orbit_camera, get_json, markdown)


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", required=True, help="the marion-server binary")
    parser.add_argument("--viewers", default="0,1,10,100")
    parser.add_argument("--viewer-codecs", default="jpeg",
                        help="what the viewers' hellos choose, a point for each: jpeg,h264")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--size", type=load.parse_size, default=(480, 270))
    parser.add_argument("--server-args", default="")
    parser.add_argument("--out", help="write the rows as CSV here")
    return parser.parse_args()


async def viewer(url, tour, codec, counts, received, index, stop):
    ws = await load.connect(url)
    await ws.send(json.dumps({"type": "hello", "codecs": [codec]}))
    welcome = json.loads(await ws.recv())
    if welcome.get("codec") != codec:
        raise RuntimeError(f"a viewer asked for {codec} and got {welcome.get('codec')}")
    await ws.send(json.dumps({"type": "tour", "action": "join", "tour": tour}))
    try:
        while not stop.is_set():
            try:
                message, picture = await asyncio.wait_for(load.receive_answer(ws), 0.5)
            except asyncio.TimeoutError:
                continue
            if message["type"] == "frame" and stop.counting:
                counts[index] += 1
                received[index] += len(picture)
    finally:
        await ws.close()


async def run_point(url, http, welcome, viewers, codec, args):
    width, height = args.size
    presenter = await load.connect(url)
    await presenter.send(json.dumps({"type": "tour", "action": "start"}))
    tour = (await load.receive_answer(presenter))[0]["tour"]
    stop = asyncio.Event()
    stop.counting = False
    counts = [0] * viewers
    received = [0] * viewers
    round_trips = []
    tasks = [asyncio.create_task(viewer(url, tour, codec, counts, received, i, stop))
             for i in range(viewers)]
    while load.metric(http, "marion_tour_viewers") < viewers:
        await asyncio.sleep(0.05)
    renders_before = skipped_before = 0.0
    presented = 0
    angle = 0.0
    start = time.perf_counter()
    warmup = 1.0
    while True:
        now = time.perf_counter() - start
        if now >= warmup and not stop.counting:
            stop.counting = True
            renders_before = load.metric(http, "marion_frames_total")
            skipped_before = load.metric(http, "marion_tour_frames_skipped_total")
            counted_from = time.perf_counter()
        if now >= warmup + args.seconds:
            break
        angle += 0.05  # a new view every frame: nothing comes from the cache
        sent = time.perf_counter()
        await presenter.send(json.dumps({"type": "render", "id": presented + 1, "width": width,
                                         "height": height,
                                         "camera": load.orbit_camera(welcome, angle)}))
        while True:
            message, _ = await load.receive_answer(presenter)
            if message["type"] == "frame":
                break
        if stop.counting:
            presented += 1
            round_trips.append((time.perf_counter() - sent) * 1000)
    seconds = time.perf_counter() - counted_from
    stop.counting = False
    renders = load.metric(http, "marion_frames_total") - renders_before
    skipped = load.metric(http, "marion_tour_frames_skipped_total") - skipped_before
    stop.set()
    await asyncio.gather(*tasks)
    await presenter.close()
    per_viewer = [c / seconds for c in counts]
    return {"viewers": viewers, "viewer_codec": codec if viewers else "",
            "presenter_fps": presented / seconds,
            "presenter_rtt_p50_ms": statistics.median(round_trips) if round_trips else float("nan"),
            "viewer_kbytes_per_s": (statistics.mean(received) / seconds / 1024 if received
                                    else float("nan")),
            "server_renders_per_s": renders / seconds,
            "viewer_fps_mean": statistics.mean(per_viewer) if per_viewer else float("nan"),
            "viewer_fps_min": min(per_viewer) if per_viewer else float("nan"),
            "skipped_per_s": skipped / seconds}


async def run(url, args):
    http = url.replace("ws://", "http://").removesuffix("/ws")
    welcome = await load.welcome(url)
    rows = []
    for viewers in (int(v) for v in args.viewers.split(",")):
        for codec in args.viewer_codecs.split(",") if viewers else ["jpeg"]:
            row = await run_point(url, http, welcome, viewers, codec, args)
            print(row, file=sys.stderr)
            rows.append(row)
    return rows


def main():
    args = parse_args()
    process, url = load.start_server(
        # The frame cache off: the orbit repeats its views at every point, and
        # every presenter frame must be a render for the counts to compare.
        args.server, ["--workers", "1", "--balancer", "least-queue", "--frame-cache-mb", "0",
                      *args.server_args.split()])
    try:
        rows = asyncio.run(run(url, args))
    finally:
        process.terminate()
        process.wait(timeout=60)
    print(load.markdown(
        [[r["viewers"], r["viewer_codec"], r["presenter_fps"], r["presenter_rtt_p50_ms"],
          r["server_renders_per_s"], r["viewer_fps_mean"], r["viewer_fps_min"],
          r["viewer_kbytes_per_s"], r["skipped_per_s"]] for r in rows],
        ["viewers", "viewers' codec", "presenter frames/s", "presenter round trip p50 ms",
         "server renders/s", "viewer frames/s (mean)", "viewer frames/s (min)",
         "viewer KiB/s", "skipped/s (all viewers)"],
        ["d", None, ".1f", ".1f", ".1f", ".1f", ".1f", ".1f", ".1f"]))
    if args.out:
        load.write_csv(args.out, rows)


if __name__ == "__main__":
    main()
