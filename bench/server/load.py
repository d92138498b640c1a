#!/usr/bin/python3
"""Load test for marion-server: end-to-end latency and frames per second
against the number of concurrent clients, per frame size.

Each client is a closed loop on its own WebSocket: it sends one render, waits
for the frame and its JPEG, and sends the next, moving the camera a little
along an orbit each time so that no two frames are alike. Per point (size x
clients) it reports the frame rate, the end-to-end latency percentiles (send
to last JPEG byte received) and the medians of the server's own queue_ms,
render_ms and encode_ms, so that end-to-end / (render + encode) at one client
shows what the network path and the protocol add.

With --tjbench it also compares the server's JPEG stage with TurboJPEG's
tjbench on a frame of each size at the same quality and settings (4:2:0,
RGBX bottom-up rows, accurate DCT, as pipeline/codec/src/ImageCodec.cpp does).

    /usr/bin/python3 bench/server/load.py --server build/release/server/marion-server \
        --clients 1,4,16,64 --sizes 640x360,1280x720 --seconds 10 --out /tmp/load.csv --tjbench

See bench/server/README.md.
"""
import argparse
import asyncio
import csv
import io
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request

import numpy
import websockets
from PIL import Image

# Options for a server this script starts: no per-connection rate limit and
# a queue long enough for 64 clients, so that the limits do not shape the curve;
# no frame cache, so that every frame is rendered and encoded (the tjbench
# comparison asks for the same view nine times; --server-args may turn it on).
SERVER_BENCH_ARGS = ["--max-render-rate", "10000", "--max-queue", "1024",
                     "--max-connections", "1024", "--idle-timeout", "3600",
                     "--frame-cache-mb", "0"]


# Render parameters sent with every request (--params).
PARAMS = {}


def parse_size(text):
    match = re.fullmatch(r"(\d+)x(\d+)", text)
    if not match:
        raise argparse.ArgumentTypeError(f"a size is WIDTHxHEIGHT, not {text!r}")
    return int(match.group(1)), int(match.group(2))


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    target = parser.add_mutually_exclusive_group(required=True)
    target.add_argument("--url", help="the server's WebSocket, e.g. ws://127.0.0.1:8080/ws")
    target.add_argument("--server", help="start this marion-server binary on a free port "
                        "(with " + " ".join(SERVER_BENCH_ARGS) + ")")
    parser.add_argument("--server-args", default="",
                        help="more options for --server, e.g. '--workers 2'")
    parser.add_argument("--clients", default="1,4,16,64",
                        help="comma-separated client counts (default 1,4,16,64)")
    parser.add_argument("--sizes", default="640x360,1280x720",
                        help="comma-separated WIDTHxHEIGHT (default 640x360,1280x720)")
    parser.add_argument("--seconds", type=float, default=10,
                        help="measured seconds per point (default 10)")
    parser.add_argument("--warmup", type=float, default=1,
                        help="seconds per point before measuring (default 1)")
    parser.add_argument("--quality", type=int, default=85, help="JPEG quality (default 85)")
    parser.add_argument("--out", help="write the results as CSV here")
    parser.add_argument("--tjbench", action="store_true",
                        help="compare the server's JPEG stage with tjbench at each size")
    parser.add_argument("--tjbench-path", default="tjbench")
    parser.add_argument("--params", default="{}",
                        help="render parameters for every request as JSON, e.g. "
                             "'{\"mitochondria.visible\": false}'")
    parser.add_argument("--render", default=None,
                        help="marion-render, for tjbench's exact pixels (default: beside "
                             "--server in the build tree)")
    args = parser.parse_args()
    args.clients = [int(c) for c in args.clients.split(",")]
    args.sizes = [parse_size(s) for s in args.sizes.split(",")]
    global PARAMS
    PARAMS = json.loads(args.params)
    if args.render is None and args.server:
        beside = os.path.join(os.path.dirname(os.path.abspath(args.server)), "..", "pipeline",
                              "tools", "marion-render")
        args.render = os.path.normpath(beside)
    return args


# --- a server of our own -----------------------------------------------------


def bench_args_without(extra):
    """SERVER_BENCH_ARGS less the options that extra gives itself (the server
    refuses an option given twice)."""
    named = {word.split("=", 1)[0] for word in extra if word.startswith("--")}
    pairs = zip(SERVER_BENCH_ARGS[::2], SERVER_BENCH_ARGS[1::2])
    return [word for option, value in pairs if option not in named for word in (option, value)]


def start_server(binary, extra):
    process = subprocess.Popen(
        [binary, "--port", "0", "--host", "127.0.0.1", "--log-level", "warn",
         *bench_args_without(extra), *extra],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300  # the cost balancer times its table first
    for line in process.stdout:
        match = re.search(r"listening on http://([^\s:/]+):(\d+)", line)
        if match:
            break
        if time.monotonic() > deadline:
            break
    else:
        raise SystemExit(f"{binary} exited with {process.wait()} before listening")
    if not match:
        process.kill()
        raise SystemExit(f"{binary} did not say 'listening on' within 300 s")
    host, port = match.group(1), int(match.group(2))
    # Keep reading stdout, so that the server never blocks on a full pipe.
    threading.Thread(target=lambda: [None for _ in process.stdout], daemon=True).start()
    deadline = time.monotonic() + 600  # the table's cost settings are timed after /readyz
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://{host}:{port}/readyz", timeout=5) as answer:
                ready = answer.status == 200
            # With the cost balancer the settings are timed while the server
            # serves; measure only once they are, so sampling takes no share.
            with urllib.request.urlopen(f"http://{host}:{port}/api/costs", timeout=5) as answer:
                sampling = json.loads(answer.read()).get("sampling", {})
            if ready and not sampling.get("settings_pending", False):
                return process, f"ws://{host}:{port}/ws"
        except OSError:
            pass
        time.sleep(0.2)
    process.kill()
    raise SystemExit(f"{binary}: not ready (with its cost table) within 600 s")


def metric(http, name):
    """The sum of a metric's samples over its labels (workers)."""
    total = 0.0
    with urllib.request.urlopen(http + "/metrics", timeout=30) as answer:
        for line in answer.read().decode().splitlines():
            if line.startswith((name + " ", name + "{")):
                total += float(line.rsplit(None, 1)[1])
    return total


def get_json(url):
    """The JSON body of GET url."""
    with urllib.request.urlopen(url, timeout=30) as answer:
        return json.loads(answer.read())


# --- clients ---------------------------------------------------------------------


async def connect(url):
    return await websockets.connect(url, max_size=2 ** 28, compression=None,
                                    ping_interval=None, open_timeout=60)


async def welcome(url):
    """The welcome of a connection that says hello and closes."""
    ws = await connect(url)
    try:
        await ws.send(json.dumps({"type": "hello"}))
        return json.loads(await ws.recv())
    finally:
        await ws.close()


async def receive_answer(ws):
    """(message, jpeg bytes or None) of the next answer."""
    message = json.loads(await ws.recv())
    jpeg = None
    if message["type"] == "frame":
        jpeg = await ws.recv()
        if not isinstance(jpeg, bytes) or len(jpeg) != message["bytes"]:
            raise RuntimeError(f"frame {message['id']}: the JPEG does not follow as announced")
    return message, jpeg


def orbit_camera(welcome, angle):
    """The welcome's framing camera turned by angle (radians) about the
    target's vertical axis."""
    camera = welcome["camera"]
    eye, target = camera["eye"], camera["target"]
    dx, dy = eye[0] - target[0], eye[1] - target[1]
    radius, start = math.hypot(dx, dy), math.atan2(dy, dx)
    return {"eye": [target[0] + radius * math.cos(start + angle),
                    target[1] + radius * math.sin(start + angle), eye[2]],
            "target": target, "up": camera.get("up", [0, 0, 1]), "fov_deg": camera["fov_deg"]}


class Point:
    """The samples of one measured point (size x clients)."""

    def __init__(self, width, height, clients):
        self.width, self.height, self.clients = width, height, clients
        self.latency_ms, self.queue_ms, self.render_ms, self.encode_ms = [], [], [], []
        self.bytes = []
        self.other = {}  # answers other than frames, by type or error code
        self.seconds = 0.0


async def client_loop(ws, index, clients, point, welcome, quality, measure_from, end):
    sent = 0
    while True:
        now = time.monotonic()
        if now >= end:
            return
        angle = 2 * math.pi * index / clients + 0.01 * sent
        request = {"type": "render", "id": sent, "width": point.width, "height": point.height,
                   "quality": quality, "camera": orbit_camera(welcome, angle), "params": PARAMS}
        started = time.monotonic()
        await ws.send(json.dumps(request))
        while True:
            message, _ = await receive_answer(ws)
            # A reprojected frame (--reproject with the frame cache on) is
            # provisional: this loop measures the exact one that follows.
            if message.get("id") == request["id"] and message.get("cache") != "reprojected":
                break
        finished = time.monotonic()
        sent += 1
        # A frame counts when it arrives inside the window, wherever it was
        # sent: with latencies near the window's length, counting only the
        # renders sent and answered inside it would undercount the rate.
        if not measure_from <= finished <= end:
            continue
        if message["type"] == "frame":
            point.latency_ms.append((finished - started) * 1000)
            point.queue_ms.append(message["queue_ms"])
            point.render_ms.append(message["render_ms"])
            point.encode_ms.append(message["encode_ms"])
            point.bytes.append(message["bytes"])
        else:
            kind = message.get("code", message["type"])
            point.other[kind] = point.other.get(kind, 0) + 1
            if kind in ("overloaded", "rate_limited"):
                await asyncio.sleep(0.02)


async def measure(url, welcome, width, height, clients, quality, warmup, seconds):
    point = Point(width, height, clients)
    sockets = await asyncio.gather(*(connect(url) for _ in range(clients)))
    try:
        measure_from = time.monotonic() + warmup
        end = measure_from + seconds
        point.seconds = seconds
        await asyncio.gather(*(client_loop(ws, i, clients, point, welcome, quality,
                                           measure_from, end) for i, ws in enumerate(sockets)))
    finally:
        await asyncio.gather(*(ws.close() for ws in sockets))
    return point


def percentile(values, q):
    return float(numpy.percentile(values, q)) if values else math.nan


def median(values):
    return percentile(values, 50)


def summarise(point):
    render, encode = median(point.render_ms), median(point.encode_ms)
    return {
        "size": f"{point.width}x{point.height}",
        "clients": point.clients,
        "frames": len(point.latency_ms),
        "fps": len(point.latency_ms) / point.seconds if point.seconds else math.nan,
        "e2e_p50_ms": median(point.latency_ms),
        "e2e_p95_ms": percentile(point.latency_ms, 95),
        "e2e_p99_ms": percentile(point.latency_ms, 99),
        "queue_ms_p50": median(point.queue_ms),
        "render_ms_p50": render,
        "encode_ms_p50": encode,
        "e2e_over_render_encode": median(point.latency_ms) / (render + encode)
        if render + encode > 0 else math.nan,
        "jpeg_kb_mean": numpy.mean(point.bytes) / 1024 if point.bytes else math.nan,
        "other_answers": ";".join(f"{k}={v}" for k, v in sorted(point.other.items())),
    }


def write_csv(path, rows):
    """Rows (dicts with the same keys) as CSV, floats to two decimals."""
    with open(path, "w", newline="") as out:
        writer = csv.DictWriter(out, list(rows[0]))
        writer.writeheader()
        writer.writerows({k: round(v, 2) if isinstance(v, float) else v for k, v in r.items()}
                         for r in rows)


def markdown(rows, columns, formats):
    lines = ["| " + " | ".join(columns) + " |",
             "|" + "|".join("---" if f is None else "---:" for f in formats) + "|"]
    for row in rows:
        cells = [str(v) if f is None else format(v, f) for v, f in zip(row, formats)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --- JPEG stage against tjbench ---------------------------------------------------


async def framing_frames(url, width, height, quality, count=9):
    """`count` frames of the framing view (no camera: the server's default,
    the same view marion-render draws), one after the other; returns the last
    JPEG and the median of the server's encode_ms."""
    ws = await connect(url)
    try:
        encode, jpeg = [], None
        for i in range(count):
            await ws.send(json.dumps({"type": "render", "id": i, "width": width,
                                      "height": height, "quality": quality, "params": PARAMS}))
            message, jpeg = await receive_answer(ws)
            if message["type"] != "frame":
                raise RuntimeError(f"no frame for the tjbench comparison: {message}")
            encode.append(message["encode_ms"])
        return jpeg, median(encode)
    finally:
        await ws.close()


def exact_pixels(render, width, height, folder):
    """The framing view rendered losslessly by marion-render (PNG), or None
    when there is no marion-render."""
    if not render or not os.access(render, os.X_OK):
        return None
    png = os.path.join(folder, "frame.png")
    settings = []
    for name, value in PARAMS.items():
        text = ("true" if value else "false") if isinstance(value, bool) else (
            ",".join(map(str, value)) if isinstance(value, list) else str(value))
        settings += ["--set", f"{name}={text}"]
    subprocess.run([render, "--width", str(width), "--height", str(height), "--out", png,
                    "--log-level", "off"] + settings, check=True, capture_output=True)
    return Image.open(png)


def tjbench_mpixels(tjbench, jpeg, quality, exact=None):
    """tjbench's compression throughput (Mpixels/s) on the frame's pixels, with
    the server's encoder settings: the exact rendered pixels when given, else
    the decoded JPEG (smoother, so it flatters tjbench a little)."""
    with tempfile.TemporaryDirectory() as folder:
        image = os.path.join(folder, "frame.ppm")
        picture = exact if exact is not None else Image.open(io.BytesIO(jpeg))
        picture.convert("RGB").save(image)
        output = subprocess.run(
            [tjbench, image, str(quality), "-subsamp", "420", "-rgbx", "-bottomup",
             "-accuratedct", "-benchtime", "2", "-warmup", "0.5", "-quiet", "-componly",
             "-nowrite"], cwd=folder, capture_output=True, text=True, check=True).stdout
    # The result row: format, subsampling, quality, width, height, Comp Perf, ...
    match = re.search(r"4:2:0\s+\d+\s+\d+\s+\d+\s+([\d.]+)\s", output)
    if not match:
        raise RuntimeError(f"cannot read tjbench's output:\n{output}")
    return float(match.group(1))


# --- main ----------------------------------------------------------------------------


async def run(args, url):
    hello = await connect(url)
    await hello.send(json.dumps({"type": "hello"}))
    welcome = json.loads(await hello.recv())
    await hello.close()
    summaries = []
    for width, height in args.sizes:
        for clients in args.clients:
            point = await measure(url, welcome, width, height, clients, args.quality,
                                  args.warmup, args.seconds)
            summary = summarise(point)
            summaries.append(summary)
            print(f"{summary['size']} x {clients:3d} clients: {summary['fps']:7.1f} frames/s, "
                  f"p50 {summary['e2e_p50_ms']:7.1f} ms, p99 {summary['e2e_p99_ms']:7.1f} ms"
                  + (f" ({summary['other_answers']})" if summary["other_answers"] else ""),
                  file=sys.stderr)
    jpeg_rows = []
    if args.tjbench:
        status_url = url.replace("ws://", "http://", 1).rsplit("/", 1)[0] + "/api/status"
        with urllib.request.urlopen(status_url, timeout=5) as answer:
            threads = json.load(answer)["workers"][0].get("encode_threads", 1)
        for width, height in args.sizes:
            # The same picture on both sides: the framing view, encoded by the
            # server (median of 9) and, losslessly rendered, by tjbench.
            jpeg, encode_ms = await framing_frames(url, width, height, args.quality)
            with tempfile.TemporaryDirectory() as folder:
                exact = exact_pixels(args.render, width, height, folder)
                reference = tjbench_mpixels(args.tjbench_path, jpeg, args.quality, exact)
            server = width * height / 1e6 / (encode_ms / 1000)
            jpeg_rows.append({"size": f"{width}x{height}", "quality": args.quality,
                              "encode_threads": threads,
                              "tjbench_image": "exact" if exact is not None else "decoded JPEG",
                              "server_encode_ms": encode_ms, "server_mpixels_s": server,
                              "tjbench_mpixels_s": reference, "server_over_tjbench":
                              server / reference})
    return welcome, summaries, jpeg_rows


def main():
    args = parse_args()
    process = None
    url = args.url
    if args.server:
        process, url = start_server(args.server, args.server_args.split())
    try:
        welcome, summaries, jpeg_rows = asyncio.run(run(args, url))
    finally:
        if process:
            process.terminate()
            process.wait(timeout=60)
    if args.out:
        with open(args.out, "w", newline="") as out:
            writer = csv.DictWriter(out, fieldnames=list(summaries[0]))
            writer.writeheader()
            writer.writerows(summaries)
        if jpeg_rows:
            root, extension = os.path.splitext(args.out)
            with open(f"{root}-jpeg{extension or '.csv'}", "w", newline="") as out:
                writer = csv.DictWriter(out, fieldnames=list(jpeg_rows[0]))
                writer.writeheader()
                writer.writerows(jpeg_rows)
    print(f"\n{url}, dataset {welcome['dataset']['name']}, quality {args.quality}, "
          f"{args.seconds:g} s per point\n")
    print(markdown(
        [(s["size"], s["clients"], s["fps"], s["e2e_p50_ms"], s["e2e_p95_ms"], s["e2e_p99_ms"],
          s["queue_ms_p50"], s["render_ms_p50"], s["encode_ms_p50"], s["e2e_over_render_encode"],
          s["other_answers"] or "—") for s in summaries],
        ["frame", "clients", "frames/s", "p50", "p95", "p99", "queue", "render", "encode",
         "e2e / (render + encode)", "other answers"],
        [None, "d", ".1f", ".1f", ".1f", ".1f", ".1f", ".1f", ".2f", ".2f", None]))
    if jpeg_rows:
        print()
        print(markdown(
            [(r["size"], r["encode_threads"], r["tjbench_image"], r["server_encode_ms"],
              r["server_mpixels_s"], r["tjbench_mpixels_s"], r["server_over_tjbench"])
             for r in jpeg_rows],
            ["frame", "encode threads", "tjbench image", "server encode (ms)",
             "server Mpixels/s", "tjbench Mpixels/s (1 thread)", "server / tjbench"],
            [None, "d", None, ".2f", ".0f", ".0f", ".2f"]))


if __name__ == "__main__":
    main()
