#!/usr/bin/python3
"""Soak test for marion-server: --duration seconds of continuous mixed traffic
while the server's resident memory (VmRSS) is sampled every --interval
seconds; prints the memory slope in MiB/hour after a warm-up.

The traffic, all at once: --renderers clients each sending --rate renders a
second (open loop, not waiting for answers) with a changing camera and size
and now and then a fixed view (frame cache hits, with the cache on); a
churner that keeps connecting and disconnecting (hello and a frame then a
clean close, a render abandoned in flight, an aborted connection, a message
over the size cap that is closed with 1009); one connection that sends a bad
message every --bad-interval seconds and checks the error code it gets.
Every render must be answered exactly once (frame, dropped or error); the
summary counts the answers that were not.

    /usr/bin/python3 bench/server/soak.py --server build/release/server/marion-server \\
        --duration 600 --out /tmp/soak.csv

Against a server already running on this machine, --url ws://HOST:PORT/ws
(its process is found by the port, or give --pid). The CSV has one row per
sample: t (s), rss_mib, frames, errors (answers received so far). See
bench/server/README.md; tests/server/test_load.py runs a short soak as a test.
"""
import argparse
import asyncio
import collections
import json
import math
import os
import random
import statistics
import sys
import time
import urllib.request

import websockets

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import load  # noqa: E402  (start_server, connect, receive_answer, orbit_camera, ...)

MIB = 1024 * 1024

# Bad messages and the error code each must be answered with (docs/protocol.md).
BAD_MESSAGES = [
    ("this is not JSON", "bad_json"),
    ('{"type": "dance"}', "bad_type"),
    ("[1, 2, 3]", "bad_type"),
    ('{"type": "render", "width": 160, "height": 90}', "missing_field"),
    ('{"type": "render", "id": 17, "width": 0, "height": 90}', "out_of_range"),
    ('{"type": "render", "id": 18, "width": 100000, "height": 90}', "too_large"),
    ('{"type": "render", "id": 19, "width": 160, "height": 90, '
     '"params": {"no.such.parameter": 1}}', "unknown_parameter"),
    (b"\x00\x01\x02", "bad_type"),
]


# Messages the server sends without being asked (docs/protocol.md).
UNASKED = ("schema", "views")


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    target = parser.add_mutually_exclusive_group(required=True)
    target.add_argument("--url", help="a running server's WebSocket, e.g. ws://127.0.0.1:8080/ws")
    target.add_argument("--server", help="start this marion-server binary on a free port "
                        "(with " + " ".join(load.SERVER_BENCH_ARGS) + ")")
    parser.add_argument("--server-args", default="--workers 1 --balancer least-queue",
                        help="more options for --server (default: '--workers 1 --balancer "
                             "least-queue')")
    parser.add_argument("--cache-mb", default="1",
                        help="--frame-cache-mb of the server --server starts (default 1: "
                             "small enough to fill within the warm-up, so that the slope "
                             "shows leaks rather than the cache filling up to its cap)")
    parser.add_argument("--pid", type=int, help="the server's process with --url (default: "
                        "the local process listening on the URL's port)")
    parser.add_argument("--duration", type=float, default=600, help="seconds (default 600)")
    parser.add_argument("--interval", type=float, default=1.0,
                        help="seconds between memory samples (default 1)")
    parser.add_argument("--warmup", type=float, default=0.2,
                        help="fraction of the run left out of the slope (default 0.2)")
    parser.add_argument("--renderers", type=int, default=3, help="rendering clients (default 3)")
    parser.add_argument("--rate", type=float, default=6,
                        help="renders per second per rendering client (default 6; the "
                             "server's --max-render-rate is 30 unless set)")
    parser.add_argument("--sizes", default="160x90,320x180,240x136",
                        help="comma-separated WIDTHxHEIGHT the renderers cycle through")
    parser.add_argument("--fixed-views", type=int, default=6,
                        help="a quarter of the renders show one of this many fixed views")
    parser.add_argument("--churn-interval", type=float, default=0.15,
                        help="seconds between the churner's connections (default 0.15)")
    parser.add_argument("--bad-interval", type=float, default=0.3,
                        help="seconds between bad messages (default 0.3)")
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--out", help="write the samples as CSV here")
    args = parser.parse_args()
    args.sizes = [load.parse_size(s) for s in args.sizes.split(",")]
    return args


# --- the server's process and memory -------------------------------------------------


def resident_bytes(pid):
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError(f"no VmRSS in /proc/{pid}/status")


def listening_pid(port):
    """The local process with a socket listening on port, or None."""
    inodes = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            with open(table) as rows:
                next(rows)
                for row in rows:
                    fields = row.split()
                    if fields[3] == "0A" and int(fields[1].rsplit(":", 1)[1], 16) == port:
                        inodes.add(f"socket:[{fields[9]}]")
        except OSError:
            continue
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                if os.readlink(f"/proc/{pid}/fd/{fd}") in inodes:
                    return int(pid)
        except OSError:
            continue
    return None


def http_status(url):
    try:
        with urllib.request.urlopen(url, timeout=10) as answer:
            return answer.status
    except OSError as error:
        return repr(error)


# --- traffic -----------------------------------------------------------------------


class Soak:
    def __init__(self, args, url, welcome):
        self.args, self.url, self.welcome = args, url, welcome
        self.stop = asyncio.Event()
        self.counts = collections.Counter()   # answers and events by kind
        self.problems = collections.Counter()  # what broke the protocol, by kind
        self.examples = {}
        self.frames = 0
        self.errors = 0
        self.unanswered = 0
        self.next_id = 0

    def problem(self, kind, detail):
        self.problems[kind] += 1
        self.examples.setdefault(kind, detail)

    def fresh_id(self):
        self.next_id += 1
        return self.next_id

    async def receive(self, ws):
        """The next answer (message, jpeg or None), past the messages a server
        sends unasked (a new render scene's schema, changed presets)."""
        while True:
            message, jpeg = await asyncio.wait_for(load.receive_answer(ws), 120)
            if message.get("type") not in UNASKED:
                return message, jpeg
            self.counts["unasked:" + message["type"]] += 1

    def camera(self, angle):
        return load.orbit_camera(self.welcome, angle)

    async def renderer(self, index):
        rng = random.Random(self.args.seed + index)
        ws = await load.connect(self.url)
        sent, order, answered = {}, {}, set()

        async def read():
            while True:
                message, jpeg = await self.receive(ws)
                id = message.get("id")
                if id not in sent:
                    self.problem("answer for an id never sent", message)
                    continue
                if id in answered:
                    self.problem("second answer", message)
                    continue
                answered.add(id)
                if message["type"] == "frame":
                    if (message["width"], message["height"]) != sent[id]:
                        self.problem("frame of the wrong size", message)
                    self.frames += 1
                    self.counts["frame:" + message.get("cache", "-")] += 1
                elif message["type"] == "dropped":
                    if order.get(message.get("replaced_by"), -1) <= order[id]:
                        self.problem("dropped for no later render", message)
                    self.counts["dropped"] += 1
                else:
                    self.errors += 1
                    self.counts["error:" + str(message.get("code"))] += 1

        reader = asyncio.create_task(read())
        step = 0
        while not self.stop.is_set() and not reader.done():
            width, height = self.args.sizes[step % len(self.args.sizes)]
            if rng.random() < 0.25:
                angle = 2 * math.pi * rng.randrange(self.args.fixed_views) / self.args.fixed_views
            else:
                angle = 0.013 * step + index
            id = self.fresh_id()
            sent[id], order[id] = (width, height), step
            await ws.send(json.dumps({"type": "render", "id": id, "width": width,
                                      "height": height, "quality": 90,
                                      "camera": self.camera(angle)}))
            step += 1
            await asyncio.sleep(1 / self.args.rate)
        deadline = time.monotonic() + 60
        while len(answered) < len(sent) and time.monotonic() < deadline and not reader.done():
            await asyncio.sleep(0.05)
        if reader.done() and reader.exception():
            self.problem("renderer connection failed", repr(reader.exception()))
        reader.cancel()
        self.unanswered += len(sent) - len(answered)
        await ws.close()

    async def churner(self):
        rng = random.Random(self.args.seed)
        round = 0
        while not self.stop.is_set():
            kind = ("clean", "abandoned", "aborted", "1009")[round % 4]
            round += 1
            try:
                ws = await load.connect(self.url)
                if kind == "clean":
                    await ws.send('{"type": "hello"}')
                    await self.receive(ws)
                    await ws.send(json.dumps({"type": "render", "id": 1, "width": 160,
                                              "height": 90, "camera": self.camera(rng.random() * 6.3)}))
                    message, _ = await self.receive(ws)
                    if message["type"] == "error":
                        self.errors += 1
                    else:
                        self.frames += 1
                    await ws.close()
                elif kind in ("abandoned", "aborted"):
                    await ws.send(json.dumps({"type": "render", "id": 1, "width": 320,
                                              "height": 180, "camera": self.camera(rng.random() * 6.3)}))
                    if kind == "abandoned":
                        await ws.close()
                    else:
                        ws.transport.abort()
                else:
                    try:
                        # Over the default --max-message-bytes (64 KiB); the
                        # server may close while it is still being sent.
                        await ws.send(json.dumps({"type": "hello", "pad": "x" * 70000}))
                    except websockets.ConnectionClosed:
                        pass
                    await asyncio.wait_for(ws.wait_closed(), 30)
                    if ws.close_code != 1009:
                        self.problem("oversized message not closed with 1009", ws.close_code)
                self.counts["churn:" + kind] += 1
            except (OSError, asyncio.TimeoutError, websockets.WebSocketException) as error:
                self.problem(f"churn {kind} failed", repr(error))
            await asyncio.sleep(self.args.churn_interval)

    async def bad_sender(self):
        ws = await load.connect(self.url)
        sent = 0
        while not self.stop.is_set():
            data, code = BAD_MESSAGES[sent % len(BAD_MESSAGES)]
            sent += 1
            await ws.send(data)
            message, _ = await self.receive(ws)
            if message.get("type") != "error" or message.get("code") != code:
                self.problem("wrong answer to a bad message", (data, message))
            self.counts["bad:" + code] += 1
            await asyncio.sleep(self.args.bad_interval)
        await ws.close()

    async def sample(self, pid, rows):
        started = time.monotonic()
        while not self.stop.is_set():
            rows.append({"t": time.monotonic() - started,
                         "rss_mib": resident_bytes(pid) / MIB,
                         "frames": self.frames, "errors": self.errors})
            try:
                await asyncio.wait_for(self.stop.wait(), self.args.interval)
            except asyncio.TimeoutError:
                pass

    async def run(self, pid):
        rows = []
        tasks = [asyncio.create_task(self.renderer(i)) for i in range(self.args.renderers)]
        tasks += [asyncio.create_task(self.churner()), asyncio.create_task(self.bad_sender()),
                  asyncio.create_task(self.sample(pid, rows))]
        await asyncio.sleep(self.args.duration)
        self.stop.set()
        for result in await asyncio.gather(*tasks, return_exceptions=True):
            if isinstance(result, BaseException):
                self.problem("traffic task failed", repr(result))
        return rows


def slope_per_hour(rows):
    """Least-squares slope of rss_mib over t, in MiB per hour."""
    if len(rows) < 2:
        return math.nan
    xs, ys = [r["t"] for r in rows], [r["rss_mib"] for r in rows]
    mean_x, mean_y = statistics.fmean(xs), statistics.fmean(ys)
    sxx = sum((x - mean_x) ** 2 for x in xs)
    return sum((x - mean_x) * (y - mean_y) for x, y in zip(xs, ys)) / sxx * 3600 if sxx else 0.0


async def hello(url):
    ws = await load.connect(url)
    await ws.send('{"type": "hello"}')
    welcome = json.loads(await ws.recv())
    await ws.close()
    return welcome


def main():
    args = parse_args()
    process, url, pid = None, args.url, args.pid
    if args.server:
        process, url = load.start_server(
            args.server, args.server_args.split() + ["--frame-cache-mb", args.cache_mb])
        pid = process.pid
    elif pid is None:
        pid = listening_pid(int(url.split("://", 1)[1].split("/", 1)[0].rsplit(":", 1)[1]))
        if pid is None:
            raise SystemExit(f"no local process listens on {url}'s port: give --pid")
    http = url.replace("ws://", "http://").removesuffix("/ws")
    try:
        welcome = asyncio.run(hello(url))
        soak = Soak(args, url, welcome)
        rows = asyncio.run(soak.run(pid))
        health = http_status(http + "/healthz")
        cache = load.get_json(http + "/api/status").get("frame_cache")
    finally:
        if process:
            process.terminate()
            process.wait(timeout=60)
    if args.out:
        load.write_csv(args.out, rows)
    warm = [r for r in rows if r["t"] >= args.warmup * args.duration]
    third = len(warm) // 3
    middle = statistics.median(r["rss_mib"] for r in warm[third:2 * third]) if third else math.nan
    last = statistics.median(r["rss_mib"] for r in warm[2 * third:]) if third else math.nan
    print(f"\n{url}, {args.duration:g} s, {args.renderers} renderers at {args.rate:g}/s, "
          f"{len(rows)} memory samples\n")
    print(load.markdown(
        [[rows[0]["rss_mib"], max(r["rss_mib"] for r in rows), middle, last, last - middle,
          slope_per_hour(warm), soak.frames, soak.errors]],
        ["RSS start (MiB)", "RSS max", "median middle third", "median last third",
         "growth", "slope (MiB/h)", "frames", "errors"],
        [".1f", ".1f", ".1f", ".1f", "+.1f", "+.1f", "d", "d"]))
    print(f"\nanswers and events: {dict(sorted(soak.counts.items()))}")
    if cache:
        print(f"frame cache: {cache}")
    print(f"/healthz after: {health}; renders never answered: {soak.unanswered}")
    for kind, count in soak.problems.items():
        print(f"PROBLEM {kind}: {count} (e.g. {str(soak.examples[kind])[:300]})")
    print(f"memory slope after the warm-up: {slope_per_hour(warm):+.1f} MiB/hour")
    if soak.problems or soak.unanswered or health != 200:
        sys.exit(1)


if __name__ == "__main__":
    main()
