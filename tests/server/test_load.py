#!/usr/bin/python3
"""The server under load, checked for behaviour (never for speed): a thousand
open WebSockets while fifty of them render, a short soak of mixed traffic in
which every render is answered exactly once and the server stays healthy,
and clients that never read their own frames not holding back one that does.

    /usr/bin/python3 tests/server/test_load.py --server build/release/server/marion-server

MARION_SOAK_SECONDS overrides the soak's length (SOAK_SECONDS). Whether the
resident memory stays flat is measured, over minutes, by the same traffic in
bench/server/soak.py (bench/README.md, "Soak"): a bound on memory growth
over a test-sized run either misses small leaks or fails on the allocator's
wobble.
"""
import asyncio
import collections
import json
import math
import os
import random
import resource
import socket
import threading
import time
import unittest

import websockets

import marion_server
from marion_server import Client, ServerTestCase, check_server_message, decode_jpeg
from marion_server import raw_ws_connect, raw_ws_frame, raw_ws_read_close, scaled
from marion_server import strict_json, verbose

# --- a thousand connections ------------------------------------------------------------

CONNECTIONS = 1000
RENDERING = 50
FRAMES_EACH = 3
# The usual default soft limit on open files. The server is started under it
# (with the hard limit left as it is) and must raise its own soft limit to
# serve more WebSockets than 1024 descriptors allow.
SERVER_NOFILE_SOFT = 1024
# Handshakes in flight at once while opening the connections.
OPENING_AT_ONCE = 100

# --- the soak ----------------------------------------------------------------------------

SOAK_SECONDS = float(os.environ.get("MARION_SOAK_SECONDS", "12"))
SOAK_RENDER_RATE = 6  # --max-render-rate; the soak's renderers send at this rate
SOAK_RENDERERS = 3
SOAK_SIZES = ((160, 90), (320, 180), (240, 136))
# A frame cache small enough to fill and evict within the soak, so that
# eviction runs under the traffic, and a few fixed views that hit it.
SOAK_CACHE_MB = 1
SOAK_FIXED_VIEWS = 6

# --- slow readers ------------------------------------------------------------------------

SLOW_READERS = 3
SLOW_MAX_PENDING_BYTES = 1 << 20
READER_FRAMES = 8

# No hot reload of scenes or shaders: a rebuild in the build tree while the
# tests run would send every connection an unasked "schema" message and
# empty the frame cache; reloads are tested in test_scene_reload.py.
PINNED = ("--watch-scenes", "0", "--watch-shaders", "0")


def camera(angle, radius=30.0, height=12.0):
    """A camera on the framing camera's orbit (docs/protocol.md's default
    eye [0, -30, 12] looking at the origin), turned by angle radians."""
    return {"eye": [radius * math.sin(angle), -radius * math.cos(angle), height],
            "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 40}


def open_files_limit(pid):
    """'Max open files' of /proc/<pid>/limits, for failure messages."""
    try:
        with open(f"/proc/{pid}/limits") as limits:
            return next((line.strip() for line in limits if line.startswith("Max open files")),
                        "?")
    except OSError as error:
        return repr(error)


def raise_open_files_limit():
    """This process's soft RLIMIT_NOFILE raised to the hard limit; returns it."""
    _, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
    return hard


async def open_ws(url):
    """A plain WebSocket (no schema checks, no pings): light enough for a thousand."""
    return await websockets.connect(url, compression=None, ping_interval=None,
                                    max_size=1 << 24, open_timeout=scaled(60),
                                    close_timeout=scaled(10))


def metric(server, name):
    return server.metrics()[0][name].total()


class LoadTestCase(ServerTestCase):
    async def asyncSetUp(self):
        await super().asyncSetUp()
        # unittest runs the loop in debug mode, whose per-callback checks
        # cost more than the server here with a thousand sockets.
        asyncio.get_running_loop().set_debug(False)


class ThousandConnections(LoadTestCase):
    SERVER_ARGS = PINNED + ("--max-connections", str(CONNECTIONS + 100),
                            "--frame-cache-mb", "0", "--idle-timeout", "600")

    @classmethod
    def setUpClass(cls):
        # Each connection is a socket here and one in the server, each
        # process under its own limit.
        hard = raise_open_files_limit()
        if hard != resource.RLIM_INFINITY and hard < CONNECTIONS + 256:
            raise unittest.SkipTest(f"the hard limit on open files ({hard}) is below "
                                    f"{CONNECTIONS + 256}")
        # The server inherits a soft limit of 1024 (the hard one unchanged).
        resource.setrlimit(resource.RLIMIT_NOFILE, (min(SERVER_NOFILE_SOFT, hard), hard))
        try:
            super().setUpClass()
        finally:
            resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))

    async def asyncSetUp(self):
        await super().asyncSetUp()
        self.sockets = []

    async def asyncTearDown(self):
        # Abort rather than close: a thousand close handshakes are slow and
        # prove nothing here.
        for ws in self.sockets:
            ws.transport.abort()
        await super().asyncTearDown()

    async def open_all(self, count):
        gate = asyncio.Semaphore(OPENING_AT_ONCE)

        async def one(index):
            async with gate:
                try:
                    return await open_ws(self.server.ws_url)
                except (OSError, asyncio.TimeoutError, websockets.WebSocketException) as error:
                    return error

        opened = await asyncio.gather(*(one(i) for i in range(count)))
        self.sockets = [ws for ws in opened if not isinstance(ws, BaseException)]
        failed = [error for error in opened if isinstance(error, BaseException)]
        if failed:
            self.fail_with_output(
                f"{len(failed)} of {count} connections failed to open (first: {failed[0]!r}); "
                f"the server's {open_files_limit(self.server.process.pid)}")

    async def hello_all(self, sockets, reference=None):
        """Every socket sends hello; the next message on each must be a welcome,
        the same on all (the first is checked against its schema)."""
        async def hello(ws):
            await ws.send('{"type":"hello"}')
            return await asyncio.wait_for(ws.recv(), scaled(60))

        texts = await asyncio.gather(*(hello(ws) for ws in sockets), return_exceptions=True)
        broken = [(i, t) for i, t in enumerate(texts) if not isinstance(t, str)]
        self.assertFalse(broken, f"{len(broken)} connections did not answer hello; first: "
                         f"{broken[:1]}" + self.server.output())
        first = strict_json(texts[0])
        check_server_message(first)
        self.assertEqual(first["type"], "welcome", first)
        if reference is not None:
            self.assertEqual(first, reference)
        different = sum(1 for text in texts if text != texts[0] and strict_json(text) != first)
        self.assertEqual(different, 0, "welcomes differ between connections")
        return first

    async def render_frames(self, index, ws):
        """FRAMES_EACH frames on distinct cameras, one after the other; an
        overloaded answer (documented: every queue full) is retried. Returns
        (frames as (id, jpeg), overloaded answers)."""
        client = Client(ws)
        frames, overloaded = [], 0
        for frame in range(FRAMES_EACH):
            angle = 2 * math.pi * (index + frame / FRAMES_EACH) / RENDERING
            for attempt in range(20):
                id = self.next_id()
                message, jpeg = await client.render(id, 160, 90, timeout=120,
                                                    camera=camera(angle))
                if message["type"] == "frame":
                    self.assertEqual((message["width"], message["height"]), (160, 90))
                    decode_jpeg(jpeg, 160, 90)
                    frames.append((id, jpeg))
                    break
                self.assertEqual((message["type"], message.get("code")), ("error", "overloaded"),
                                 f"render {id} of connection {index}: {message}")
                overloaded += 1
                await asyncio.sleep(0.2 * (attempt + 1))
            else:
                self.fail(f"connection {index}: overloaded 20 times in a row")
        return frames, overloaded

    async def test_a_thousand_open_connections_while_fifty_render(self):
        # Started under a soft limit of 1024 descriptors, the server must have
        # raised its own: else the accepts past it fail (EMFILE).
        limit = open_files_limit(self.server.process.pid)
        fields = limit.split()
        soft = fields[3] if len(fields) > 3 else "?"
        if soft != "unlimited" and not (soft.isdigit() and int(soft) >= CONNECTIONS + 100):
            self.fail(f"marion-server, started with a soft limit of {SERVER_NOFILE_SOFT} open "
                      f"files, still has {limit!r}: it cannot hold {CONNECTIONS} WebSockets "
                      "(it should raise its soft RLIMIT_NOFILE to the hard limit)")
        before = self.eventually(lambda: metric(self.server, "marion_connections_total"))
        rendered = self.eventually(lambda: metric(self.server, "marion_frames_total"))
        await self.open_all(CONNECTIONS)

        def all_counted():
            status = self.server.get_json("/api/status")
            self.assertEqual(status["connections"], CONNECTIONS)
            self.assertEqual(metric(self.server, "marion_connections"), CONNECTIONS)
            self.assertEqual(metric(self.server, "marion_connections_total"),
                             before + CONNECTIONS)
        self.eventually(all_counted, timeout=20)

        welcome = await self.hello_all(self.sockets)
        renderers, idle = self.sockets[:RENDERING], self.sockets[RENDERING:]
        # 50 render at once (each its own cameras) beside 950 that only wait.
        results = await asyncio.gather(*(self.render_frames(i, ws)
                                         for i, ws in enumerate(renderers)))
        overloaded = sum(count for _, count in results)
        verbose(f"{RENDERING} x {FRAMES_EACH} frames beside {len(idle)} idle connections, "
                f"{overloaded} overloaded answers retried")
        for index, (frames, _) in enumerate(results):
            self.assertEqual(len(frames), FRAMES_EACH, f"connection {index}")
        jpegs = {jpeg for frames, _ in results for _, jpeg in frames}
        self.assertGreater(len(jpegs), RENDERING, "distinct cameras gave the same frames")
        self.assertGreaterEqual(
            self.eventually(lambda: metric(self.server, "marion_frames_total")),
            rendered + RENDERING * FRAMES_EACH)

        # The idle ones are all still open and served, and were sent nothing
        # meanwhile: the next message on each answers its hello.
        await self.hello_all(idle, reference=welcome)
        self.eventually(all_counted, timeout=20)
        self.assertEqual(self.server.http("GET", "/healthz")[0], 200)

        # Closing them all counts them all out.
        await asyncio.gather(*(ws.close() for ws in self.sockets))
        self.sockets = []
        self.server.wait_idle(timeout=60)
        self.assertEqual(metric(self.server, "marion_connections"), 0)


# --- soak --------------------------------------------------------------------------------


class Answers:
    """The answers of one connection's renders, by id: each must come exactly
    once, after at most one provisional (reprojected) frame."""

    def __init__(self, test, name):
        self.test, self.name = test, name
        self.sent = {}      # id -> (width, height)
        self.answers = {}   # id -> answer kind
        self.provisional = set()  # ids answered first by a reprojected frame
        self.order = []     # ids in sending order

    def send(self, id, width, height):
        self.sent[id] = (width, height)
        self.order.append(id)

    def answer(self, message, jpeg):
        id = message.get("id")
        self.test.assertIn(id, self.sent, f"{self.name}: answer for an id never sent: {message}")
        self.test.assertNotIn(id, self.answers,
                              f"{self.name}: second answer for {id}: {message} after "
                              f"{self.answers.get(id)}")
        if message["type"] == "frame" and message.get("cache") == "reprojected":
            # Provisional: the exact frame or "dropped" must follow.
            self.test.assertNotIn(id, self.provisional, f"{self.name}: two warps for {id}")
            width, height = self.sent[id]
            self.test.assertEqual((message["width"], message["height"]), (width, height))
            decode_jpeg(jpeg, width, height)
            self.provisional.add(id)
            return "frame:reprojected"
        if message["type"] == "frame":
            width, height = self.sent[id]
            self.test.assertEqual((message["width"], message["height"]), (width, height))
            decode_jpeg(jpeg, width, height)
            kind = "frame:" + message.get("cache", "-")
        elif message["type"] == "dropped":
            # Replaced by a later render of the same connection.
            self.test.assertIn(message["replaced_by"], self.sent, message)
            self.test.assertGreater(self.order.index(message["replaced_by"]),
                                    self.order.index(id), message)
            kind = "dropped"
        else:
            self.test.assertEqual(message["type"], "error", message)
            self.test.assertIn(message["code"], ("rate_limited", "overloaded"),
                               f"{self.name}: {message}")
            kind = message["code"]
        self.answers[id] = kind
        return kind

    @property
    def unanswered(self):
        return [id for id in self.order if id not in self.answers]


# Bad messages and the error code each must be answered with (docs/protocol.md).
BAD_MESSAGES = [
    ("text", "this is not JSON", "bad_json", None),
    ("text", '{"type": "dance"}', "bad_type", None),
    ("text", "[1, 2, 3]", "bad_type", None),
    ("text", '{"type": "render", "width": 160, "height": 90}', "missing_field", None),
    ("text", '{"type": "render", "id": 17, "width": 0, "height": 90}', "out_of_range", 17),
    ("text", '{"type": "render", "id": 18, "width": 100000, "height": 90}', "too_large", 18),
    ("text", '{"type": "render", "id": 19, "width": 160, "height": 90, '
             '"params": {"no.such.parameter": 1}}', "unknown_parameter", 19),
    ("text", '{"type": "render", "id": 20, "width": 160, "height": 90, "quality": 101}',
     "out_of_range", 20),
    ("binary", b"\x00\x01\x02", "bad_type", None),
]


class Soak(LoadTestCase):
    SERVER_ARGS = PINNED + ("--max-render-rate", str(SOAK_RENDER_RATE),
                            "--frame-cache-mb", str(SOAK_CACHE_MB), "--idle-timeout", "600")

    async def renderer(self, index, stop, rng):
        """Renders at the rate limit with a changing camera and size, a
        fixed view now and then (cache hits); reads every answer."""
        client = await self.connect()
        answers = Answers(self, f"renderer {index}")
        self.ledgers.append(answers)

        async def read():
            while True:
                message, jpeg = await client.recv_message(timeout=120)
                self.counts[answers.answer(message, jpeg)] += 1

        reader = asyncio.create_task(read())
        try:
            step = 0
            while not stop.is_set():
                if reader.done():
                    reader.result()  # raises what failed
                width, height = SOAK_SIZES[step % len(SOAK_SIZES)]
                if rng.random() < 0.25:
                    angle = 2 * math.pi * rng.randrange(SOAK_FIXED_VIEWS) / SOAK_FIXED_VIEWS
                else:
                    angle = 0.013 * step + index
                id = self.next_id()
                answers.send(id, width, height)
                await client.send_json({"type": "render", "id": id, "width": width,
                                        "height": height, "quality": 90,
                                        "camera": camera(angle)})
                step += 1
                await asyncio.sleep(1.0 / SOAK_RENDER_RATE)
            # Every render answered, then nothing more: the next message
            # answers a hello.
            deadline = time.monotonic() + scaled(60)
            while answers.unanswered and time.monotonic() < deadline and not reader.done():
                await asyncio.sleep(0.05)
            if reader.done():
                reader.result()  # raises what failed
            if answers.unanswered:
                # What the server knew of it: its cache, workers and log.
                status = self.server.get_json("/api/status")
                self.fail(f"renderer {index}: never answered {answers.unanswered}; frame cache "
                          f"{status['frame_cache']}, workers "
                          f"{[(w['load'], w['frames'], w['errors']) for w in status['workers']]}"
                          + self.server.output())
        finally:
            reader.cancel()
            try:
                await reader
            except asyncio.CancelledError:
                pass
        welcome = await client.hello()
        self.assertEqual(welcome["type"], "welcome")
        await client.close()

    async def churner(self, stop, rng):
        """Connections that come and go: hello and a frame then a clean
        close, a render abandoned in flight, a reset socket, a message over
        the size cap (closed with 1009)."""
        round = 0
        host, port = self.server.host, self.server.port
        while not stop.is_set():
            kind = round % 4
            round += 1
            if kind == 0:
                client = await Client.connect(self.server.ws_url)
                await client.hello()
                message, _ = await client.render(self.next_id(), 160, 90, timeout=120,
                                                 camera=camera(rng.random() * 6.3))
                self.assertIn(message["type"], ("frame", "error"), message)
                if message["type"] == "error":
                    self.assertEqual(message["code"], "overloaded", message)
                await client.close()
                self.counts["churn:clean"] += 1
            elif kind == 1:
                client = await Client.connect(self.server.ws_url)
                await client.send_json({"type": "render", "id": self.next_id(), "width": 320,
                                        "height": 180, "camera": camera(rng.random() * 6.3)})
                await client.close()  # before its answer
                self.counts["churn:abandoned"] += 1
            elif kind == 2:
                def reset():
                    sock, _ = raw_ws_connect(host, port)
                    payload = json.dumps({"type": "render", "id": 1, "width": 160,
                                          "height": 90, "camera": camera(rng.random())})
                    sock.sendall(raw_ws_frame(0x1, payload.encode()))
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER,
                                    b"\x01\x00\x00\x00\x00\x00\x00\x00")
                    sock.close()  # RST, no close handshake
                await asyncio.to_thread(reset)
                self.counts["churn:reset"] += 1
            else:
                client = await Client.connect(self.server.ws_url)
                try:
                    # Over the 64 KiB --max-message-bytes; the server may
                    # close while it is still being sent.
                    await client.send(json.dumps({"type": "hello", "pad": "x" * 70000}))
                except websockets.ConnectionClosed:
                    pass
                code, reason, _ = await client.wait_closed(timeout=30)
                self.assertEqual(code, 1009, reason)
                self.counts["churn:1009"] += 1
            await asyncio.sleep(0.15)

    async def bad_sender(self, stop):
        """One connection that sends a bad message every 0.3 s; each gets its error."""
        client = await self.connect()
        sent = 0
        while not stop.is_set():
            kind, data, code, id = BAD_MESSAGES[sent % len(BAD_MESSAGES)]
            sent += 1
            await client.send(data)
            message, _ = await client.recv_message(timeout=60)
            self.assertEqual((message["type"], message.get("code"), message.get("id")),
                             ("error", code, id), f"for {data!r}: {message}")
            self.counts["bad:" + code] += 1
            await asyncio.sleep(0.3)
        await client.hello()  # still open and serving
        await client.close()

    async def test_every_render_is_answered_once_under_mixed_traffic(self):
        self.counts = collections.Counter()
        self.ledgers = []
        rng = random.Random(11)
        stop = asyncio.Event()
        tasks = [asyncio.create_task(self.renderer(i, stop, random.Random(i)))
                 for i in range(SOAK_RENDERERS)]
        tasks += [asyncio.create_task(self.churner(stop, rng)),
                  asyncio.create_task(self.bad_sender(stop))]
        ends = time.monotonic() + SOAK_SECONDS
        # Stop early (and report) when any task fails.
        await asyncio.wait(tasks, timeout=SOAK_SECONDS, return_when=asyncio.FIRST_EXCEPTION)
        stop.set()
        results = await asyncio.gather(*tasks, return_exceptions=True)
        for result in results:
            if isinstance(result, BaseException):
                raise result
        self.assertGreaterEqual(time.monotonic(), ends - 1, "a traffic task ended early")
        verbose(f"soak {SOAK_SECONDS:.0f} s: {dict(sorted(self.counts.items()))}")

        # Traffic of every kind happened.
        frames = sum(v for k, v in self.counts.items() if k.startswith("frame:"))
        self.assertGreater(frames, 0)
        for kind in ("churn:clean", "churn:abandoned", "churn:reset", "churn:1009"):
            self.assertGreater(self.counts[kind], 0, kind)
        self.assertGreater(sum(v for k, v in self.counts.items() if k.startswith("bad:")), 0)

        # Healthy after: /healthz, no render failed, nothing left open.
        self.assertEqual(self.server.http("GET", "/healthz")[0], 200)
        errors = self.server.metrics()[0]["marion_errors_total"]
        internal = sum(v for _, labels, v in errors.samples if labels.get("code") == "internal")
        self.assertEqual(internal, 0, "renders failed on the server" + self.server.output())
        self.server.wait_idle(timeout=60)
        self.assertEqual(sum(w["errors"] for w in self.server.get_json("/api/status")["workers"]),
                         0)


# --- clients that never read ---------------------------------------------------------------


class SlowReaders(LoadTestCase):
    # A connection may have 1 MiB unsent: the slow readers' own frames pass
    # that within seconds, a reading client's never do. The frame cache on,
    # so that a slow reader's repeats of one view pile up its bytes without
    # costing renders (a few MiB of frames fill the kernel's socket buffers
    # before anything waits in the server).
    SERVER_ARGS = PINNED + ("--max-pending-bytes", str(SLOW_MAX_PENDING_BYTES),
                            "--frame-cache-mb", "64")

    async def test_clients_that_never_read_their_frames_do_not_hold_back_one_that_does(self):
        host, port = self.server.host, self.server.port
        stop = threading.Event()

        def flood(index):
            """A tiny receive window, never read: large detailed frames of its
            own (1920x1080 at quality 100, the low preset's scale so they come
            fast; about 0.4 MB each), ten a second, every other one a new
            camera (a render) and the rest its first view again (from the
            cache), until stopped or the server shuts it out."""
            sock, pending = raw_ws_connect(host, port, receive_buffer=4096)
            sock.settimeout(scaled(2))
            sent = 0
            why = "stopped"
            while not stop.is_set():
                view = index + 0.05 * sent if sent % 2 else index
                payload = json.dumps({"type": "render", "id": 9_000_000 + 1000 * index + sent,
                                      "width": 1920, "height": 1080, "quality": 100,
                                      "preset": "low", "camera": camera(view)})
                try:
                    sock.sendall(raw_ws_frame(0x1, payload.encode()))
                except OSError as error:  # the server shut it (or its buffers are full)
                    why = f"send failed: {error!r}"
                    break
                sent += 1
                time.sleep(0.1)
            return sock, pending, sent, why

        floods = [asyncio.create_task(asyncio.to_thread(flood, i)) for i in range(SLOW_READERS)]
        try:
            # (Polled in a thread: the floods' threads start once the loop runs.)
            await asyncio.to_thread(
                self.server.wait_until,
                lambda: self.server.get_json("/api/status")["connections"] >= SLOW_READERS, 20,
                "the slow readers to connect")
            # The reading client gets every one of its frames, in order, while
            # the others' frames pile up unsent.
            reader = await self.connect()
            for i in range(READER_FRAMES):
                id = self.next_id()
                message, jpeg = await reader.render(id, 320, 180, timeout=120,
                                                    camera=camera(0.3 * i))
                self.assertEqual(message["type"], "frame", message)
                decode_jpeg(jpeg, 320, 180)
            # The slow ones are let go; the reader stays open and served.
            await asyncio.to_thread(
                self.server.wait_until,
                lambda: self.server.get_json("/api/status")["connections"] == 1, 60,
                "the server to close the clients that do not read")
            self.assertTrue(reader.open)
            await reader.frame(self.next_id(), 320, 180)
        finally:
            stop.set()
            flooded = await asyncio.gather(*floods)
        for sock, pending, sent, why in flooded:
            # A close frame may not get through the full buffers (the socket
            # is shut 5 s after it); one that does must say 1008.
            code, reason, frames = await asyncio.to_thread(raw_ws_read_close, sock, pending, 30)
            sock.close()
            verbose(f"slow reader: {sent} renders sent ({why}), {frames} frames in its "
                    f"buffers, closed with {code} {reason!r}")
            self.assertIn(code, (1008, None),
                          f"closed with {code} {reason!r} after {sent} renders, {frames} frames "
                          f"({why})")
            if code == 1008:
                self.assertIn("does not read", reason)
        await reader.close()
        self.server.wait_idle()
        self.assertEqual(self.server.http("GET", "/healthz")[0], 200)


if __name__ == "__main__":
    marion_server.main()
