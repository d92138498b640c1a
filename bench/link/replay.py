#!/usr/bin/python3
"""The link-limited regime (bench/README.md, "Where the link limits"): what
each codec's frames/s is through a shaped link when the renderer costs
nothing, as with a GPU, where llvmpipe's renders would otherwise set the
pace.

First marion-server renders a drag (the web client's "low" preset, a small
orbit step per frame) at each size, once as JPEG and once as one H.264
stream, and each frame again at JPEG quality 100 (the same preset) as the
reference the two are measured against (PSNR; a JPEG itself, so it
favours JPEG by about a dB: the codec study's PSNR is against raw
pixels). Then, for each link profile (shaped_link.py), a replay server on
the link's host end answers each render at once with the next recorded
frame (its queue, render and encode times 0), and a client on the phone's
end keeps --depths renders in flight for --warm-up and then --seconds,
measured: a fixed number, or `auto`, as many as the web client would (its
own FrameBudget, run in node by budget_depth.mjs, fed each frame's
figures): frames/s, bytes/s and the
round trip of each render, through the same packets, tbf queue, delay and
loss the browser runs in links.py. Only the renderer is taken out; the
bytes are marion-server's.

    sudo /usr/bin/python3 bench/link/replay.py --server build/release/server/marion-server \\
        --out bench/link/replay-llvmpipe.csv [--profiles poor-4g,good-4g,3g] \\
        [--sizes 640x360,1280x720,1920x1080] [--depths 1,3,auto] [--max-depth N] \\
        [--seconds 10] [--warm-up 2] [--recording frames.pickle]
"""
import argparse
import asyncio
import csv
import io
import json
import os
import pathlib
import pickle
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request

import av
import numpy
import websockets
from PIL import Image

import shaped_link

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(ROOT / "tests" / "server"))
import marion_server  # noqa: E402

PORT = 18481
CAMERA = {"eye": [0, -30, 12], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 40}
TCP_NOTSENT_LOWAT = 25  # linux/tcp.h
STEP_DEG = 0.5  # a finger's move between two drag frames
FIELDS = ["profile", "rtt_ms", "mbit", "loss", "size", "codec", "depth", "seconds", "frames",
          "fps", "kbytes_per_s", "bytes_per_frame", "psnr_db", "rtt_p50_ms", "rtt_p95_ms",
          "keyframes", "depth_median"]


# --- recording ---------------------------------------------------------------------------------

def decode_h264(units):
    context = av.CodecContext.create("h264", "r")
    pictures = []
    for unit in units:
        for frame in context.decode(av.Packet(unit)):
            pictures.append(frame.reformat(format="rgb24", src_colorspace="ITU709").to_ndarray())
    return pictures


def decode_jpeg(data):
    return numpy.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def psnr(a, b):
    h, w = min(a.shape[0], b.shape[0]), min(a.shape[1], b.shape[1])
    error = numpy.mean((a[:h, :w].astype(float) - b[:h, :w].astype(float)) ** 2)
    return 10 * numpy.log10(255 ** 2 / max(error, 1e-12))


async def record(url, sizes, frames):
    """{size: {"jpeg": [(header, bytes)], "h264": [...], "psnr": {codec: dB}}}."""
    recorded = {}
    for width, height in sizes:
        size = f"{width}x{height}"
        cameras = [marion_server.orbited(CAMERA, STEP_DEG * i) for i in range(frames)]
        entry = {}
        references = []
        async with websockets.connect(url, max_size=None) as ws:
            for i, camera in enumerate(cameras):
                await ws.send(json.dumps({"type": "render", "id": i + 1, "width": width,
                                          "height": height, "camera": camera, "preset": "low",
                                          "quality": 100}))
                references.append(await frame_of(ws))
        for codec in ("jpeg", "h264"):
            async with websockets.connect(url, max_size=None) as ws:
                await ws.send(json.dumps({"type": "hello", "codecs": [codec]}))
                welcome = json.loads(await ws.recv())
                assert welcome["codec"] == codec, welcome
                got = []
                for i, camera in enumerate(cameras):
                    await ws.send(json.dumps({"type": "render", "id": i + 1, "width": width,
                                              "height": height, "camera": camera,
                                              "preset": "low"}))
                    got.append(await frame_of(ws))
            entry[codec] = got
        reference = [decode_jpeg(data) for _, data in references]
        pictures = {"jpeg": [decode_jpeg(data) for _, data in entry["jpeg"]],
                    "h264": decode_h264([data for _, data in entry["h264"]])}
        entry["psnr"] = {codec: statistics.mean(psnr(p, r) for p, r in zip(pictures[codec],
                                                                             reference))
                         for codec in pictures}
        print(f"recorded {size}: " + ", ".join(
            f"{codec} {statistics.mean(len(d) for _, d in entry[codec]) / 1024:.1f} KiB/frame "
            f"{entry['psnr'][codec]:.1f} dB" for codec in ("jpeg", "h264")), file=sys.stderr)
        recorded[size] = entry
    return recorded


async def frame_of(ws):
    while True:
        message = json.loads(await ws.recv())
        if message["type"] == "frame":
            return message, await ws.recv()
        if message["type"] == "error":
            raise RuntimeError(message)


# --- replay server and client -------------------------------------------------------------------

def serve(recording, host, port):
    """Answers each render at once with the next frame of the size and codec
    the connection's path names (/SIZE/CODEC)."""
    with open(recording, "rb") as f:
        recorded = pickle.load(f)

    async def handler(ws, path):
        # As marion-server's sockets (--tcp-unsent-bytes; asyncio sets
        # TCP_NODELAY itself).
        ws.transport.get_extra_info("socket").setsockopt(
            socket.IPPROTO_TCP, TCP_NOTSENT_LOWAT, 128 * 1024)
        _, size, codec = path.split("/")
        frames = recorded[size][codec]
        index = 0
        async for text in ws:
            request = json.loads(text)
            header, data = frames[index % len(frames)]
            index += 1
            # Answered at once, as by a renderer that costs nothing: the
            # frame says so (the client's budget reads these).
            await ws.send(json.dumps(dict(header, id=request["id"], queue_ms=0.0, render_ms=0.0,
                                          encode_ms=0.0)))
            await ws.send(data)

    async def main():
        async with websockets.serve(handler, host, port, max_size=None, compression=None):
            print("replay: serving", file=sys.stderr, flush=True)
            await asyncio.Future()

    asyncio.run(main())


class WebClientDepth:
    """The web client's renders in flight (`--depths auto`): its own
    FrameBudget, in node (budget_depth.mjs), fed each frame's figures."""

    def __init__(self, max_depth=None):
        command = ["node", str(HERE / "budget_depth.mjs")]
        if max_depth:
            command += ["--max-depth", str(max_depth)]
        self._node = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True, bufsize=1)
        self.depth = 1

    def observe(self, header, data, rtt_ms, header_ms):
        server_ms = header["queue_ms"] + header["render_ms"] + header["encode_ms"]
        self._node.stdin.write(json.dumps({"pixels": header["width"] * header["height"],
                                           "serverMs": server_ms, "bytes": len(data),
                                           "roundTripMs": rtt_ms, "headerMs": header_ms}) + "\n")
        self.depth = json.loads(self._node.stdout.readline())["depth"]
        return self.depth

    def close(self):
        self._node.stdin.close()
        self._node.wait()


async def drive(url, depth, seconds, max_depth=None, warm_up=0.0):
    """Keeps `depth` renders in flight for `warm_up` and then `seconds`
    ("auto": as many as the web client would), measuring the `seconds`:
    (frames, bytes, round trips in ms, keyframes, elapsed, the depths
    chosen)."""
    chooser = WebClientDepth(max_depth) if depth == "auto" else None
    async with websockets.connect(url, max_size=None, compression=None) as ws:
        sent = {}
        next_id = 1
        frames = 0
        received = 0
        keyframes = 0
        rtts = []
        chosen = []
        start = time.monotonic() + warm_up  # of the measured window
        wanted = chooser.depth if chooser else int(depth)

        async def top_up():
            nonlocal next_id
            while len(sent) < wanted:
                sent[next_id] = time.monotonic()
                await ws.send(json.dumps({"type": "render", "id": next_id}))
                next_id += 1

        await top_up()
        while time.monotonic() - start < seconds:
            header = json.loads(await ws.recv())
            header_at = time.monotonic()
            data = await ws.recv()
            sent_at = sent.pop(header["id"])
            rtt_ms = (time.monotonic() - sent_at) * 1000
            measured = sent_at >= start  # asked for in the measured window
            if measured:
                rtts.append(rtt_ms)
                frames += 1
                received += len(data)
                keyframes += bool(header.get("keyframe"))
            if chooser:
                wanted = chooser.observe(header, data, rtt_ms, (header_at - sent_at) * 1000)
                if measured:
                    chosen.append(wanted)
            await top_up()
        elapsed = time.monotonic() - start
    if chooser:
        chooser.close()
    return frames, received, rtts, keyframes, elapsed, chosen


def client(url, depth, seconds, max_depth=None, warm_up=0.0):
    frames, received, rtts, keyframes, elapsed, chosen = asyncio.run(
        drive(url, depth, seconds, max_depth, warm_up))
    rtts.sort()
    print(json.dumps({"frames": frames, "bytes": received, "seconds": elapsed,
                      "rtt_p50_ms": rtts[len(rtts) // 2] if rtts else None,
                      "rtt_p95_ms": rtts[int(len(rtts) * 0.95)] if rtts else None,
                      "keyframes": keyframes,
                      "depth_median": statistics.median(chosen) if chosen else None}))


# --- the run -------------------------------------------------------------------------------------

def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", help="marion-server, to record the frames")
    parser.add_argument("--out", type=pathlib.Path)
    parser.add_argument("--profiles", default="poor-4g,good-4g,3g")
    parser.add_argument("--sizes", default="640x360,1280x720,1920x1080")
    parser.add_argument("--depths", default="1,3,auto",
                        help="renders in flight; auto: as many as the web client's budget keeps")
    parser.add_argument("--max-depth", type=int, help="the web client's cap, for auto")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--warm-up", type=float, default=2.0,
                        help="seconds driven before the measured ones (TCP's window and the "
                             "web client's budget learn the link, as in a session's earlier drags)")
    parser.add_argument("--frames", type=int, default=40, help="recorded per size and codec")
    parser.add_argument("--recording", type=pathlib.Path, help="reuse (or keep) the frames")
    # Internal: the two ends of a replay.
    parser.add_argument("--serve", type=pathlib.Path, help=argparse.SUPPRESS)
    parser.add_argument("--client", help=argparse.SUPPRESS)
    parser.add_argument("--depth", default="1", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        serve(args.serve, shaped_link.HOST_IP, PORT)
        return
    if args.client:
        client(args.client, args.depth, args.seconds, args.max_depth, args.warm_up)
        return
    profiles = [p for p in args.profiles.split(",") if p]
    if profiles and os.geteuid() != 0:
        sys.exit("replay.py: needs root (shaped_link.py: namespaces, TUN devices, tc)")
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    recording = args.recording
    if recording is None or not recording.exists():
        if not args.server:
            sys.exit("replay.py: --server is needed to record the frames")
        recording = recording or pathlib.Path(tempfile.mkstemp(suffix=".pickle")[1])
        recorded = record_with_server(args.server, sizes, args.frames)
        with open(recording, "wb") as f:
            pickle.dump(recorded, f)
    with open(recording, "rb") as f:
        recorded = pickle.load(f)

    rows = []
    for profile in profiles:  # none: record (and say the PSNR) only
        with shaped_link.shaped_link(profile) as link:
            server = subprocess.Popen([sys.executable, __file__, "--serve", str(recording)],
                                      stderr=subprocess.PIPE, text=True)
            try:
                server.stderr.readline()  # serving
                for width, height in sizes:
                    size = f"{width}x{height}"
                    for codec in ("jpeg", "h264"):
                        for depth in args.depths.split(","):
                            rows.append(run_client(link, size, codec, depth, args.seconds,
                                                   recorded[size]["psnr"][codec],
                                                   args.max_depth, args.warm_up))
                            print(format_row(rows[-1]), file=sys.stderr)
            finally:
                server.terminate()
                server.wait()
    if args.out and rows:
        with open(args.out, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=FIELDS)
            writer.writeheader()
            writer.writerows(rows)
    print_table(rows)


def record_with_server(server_path, sizes, frames):
    env = dict(os.environ, MARION_LOG_LEVEL="warn")
    server = subprocess.Popen(
        [server_path, "--host", "127.0.0.1", "--port", str(PORT), "--workers", "1",
         "--balancer", "least-queue", "--frame-cache-mb", "0", "--max-render-rate", "1000"],
        env=env)
    try:
        deadline = time.monotonic() + 180
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{PORT}/readyz", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        return asyncio.run(record(f"ws://127.0.0.1:{PORT}/ws", sizes, frames))
    finally:
        server.terminate()
        server.wait()


def run_client(link, size, codec, depth, seconds, psnr_db, max_depth=None, warm_up=0.0):
    url = f"ws://{shaped_link.HOST_IP}:{PORT}/{size}/{codec}"
    command = ["ip", "netns", "exec", link["namespace"], sys.executable, __file__,
               "--client", url, "--depth", str(depth), "--seconds", str(seconds),
               "--warm-up", str(warm_up)]
    if max_depth:
        command += ["--max-depth", str(max_depth)]
    out = subprocess.run(command, check=True, capture_output=True, text=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    elapsed = result["seconds"]
    return {"profile": link["profile"], "rtt_ms": link["rtt_ms"], "mbit": link["mbit"],
            "loss": link["loss"], "size": size, "codec": codec, "depth": depth,
            "seconds": round(elapsed, 2), "frames": result["frames"],
            "fps": round(result["frames"] / elapsed, 1),
            "kbytes_per_s": round(result["bytes"] / elapsed / 1024, 1),
            "bytes_per_frame": round(result["bytes"] / max(result["frames"], 1)),
            "psnr_db": round(psnr_db, 1),
            "rtt_p50_ms": round(result["rtt_p50_ms"], 1) if result["rtt_p50_ms"] else "",
            "rtt_p95_ms": round(result["rtt_p95_ms"], 1) if result["rtt_p95_ms"] else "",
            "keyframes": result["keyframes"],
            "depth_median": result["depth_median"] if result["depth_median"] else ""}


def format_row(row):
    chosen = f" (median {row['depth_median']})" if row["depth_median"] else ""
    return (f"{row['profile']} {row['size']} {row['codec']} depth {row['depth']}{chosen}: "
            f"{row['fps']} frames/s, {row['kbytes_per_s']} KiB/s, "
            f"round trip p50 {row['rtt_p50_ms']} ms")


def print_table(rows):
    print("| link | size | depth | JPEG frames/s | H.264 frames/s | ratio | JPEG / H.264 KiB a frame "
          "| PSNR JPEG / H.264 | round trip p50 JPEG / H.264 |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    keyed = {(r["profile"], r["size"], r["depth"], r["codec"]): r for r in rows}
    for (profile, size, depth, codec), jpeg in keyed.items():
        if codec != "jpeg" or (profile, size, depth, "h264") not in keyed:
            continue
        h264 = keyed[(profile, size, depth, "h264")]
        ratio = h264["fps"] / jpeg["fps"] if jpeg["fps"] else float("nan")
        print(f"| {profile} | {size} | {depth} | {jpeg['fps']} | {h264['fps']} | {ratio:.2f} "
              f"| {jpeg['bytes_per_frame'] / 1024:.1f} / {h264['bytes_per_frame'] / 1024:.1f} "
              f"| {jpeg['psnr_db']} / {h264['psnr_db']} dB "
              f"| {jpeg['rtt_p50_ms']} / {h264['rtt_p50_ms']} ms |")


if __name__ == "__main__":
    main()
