"""Harness for the server tests: starts marion-server, talks HTTP and WebSocket
to it, and checks every server message against docs/protocol/*.schema.json.

A test module calls main() instead of unittest.main(); it takes the server
binary from `--server PATH` on the command line (tests/server/CMakeLists.txt
passes $<TARGET_FILE:marion-server>) and hands the rest to unittest.

Timeouts are generous for llvmpipe on two cores and are multiplied by
MARION_TEST_TIME_SCALE (default 1, or 4 when the binary is built with
AddressSanitizer, 6 with ThreadSanitizer)."""
import asyncio
import base64
import ctypes
import http.client
import io
import json
import math
import os
import pathlib
import queue
import re
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import jsonschema
import numpy
import websockets
from PIL import Image

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCHEMA_DIR = ROOT / "docs" / "protocol"
SERVER_MESSAGE_TYPES = ("welcome", "schema", "views", "tour", "frame", "dropped", "error")
# Sent by the server on its own after a reload, between any two answers.
UNASKED_MESSAGE_TYPES = ("schema", "views")
CLIENT_MESSAGE_TYPES = ("hello", "render", "tour-request")

SERVER = None  # the binary under test, set by main()
TIME_SCALE = 1.0

STARTUP_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 30.0
ANSWER_TIMEOUT_S = 30.0
LISTENING = re.compile(r"listening on http://(\[[^\]]+\]|[^\s:/]+):(\d+)")


def scaled(seconds):
    """A timeout in seconds, scaled for slow builds (ASan) or machines."""
    return seconds * TIME_SCALE


# --- schemas -----------------------------------------------------------------


def load_validators():
    validators = {}
    for name in SERVER_MESSAGE_TYPES + CLIENT_MESSAGE_TYPES:
        schema = json.loads((SCHEMA_DIR / f"{name}.schema.json").read_text())
        jsonschema.Draft202012Validator.check_schema(schema)
        validators[name] = jsonschema.Draft202012Validator(schema)
    return validators


VALIDATORS = load_validators()


def schema_errors(message, kind=None):
    """The schema violations of a decoded message, as strings; kind defaults to
    its "type". An unknown type is itself a violation."""
    if kind is None:
        kind = message.get("type") if isinstance(message, dict) else None
    if kind not in VALIDATORS:
        return [f"no schema for a message of type {kind!r}: {message!r}"]
    return [
        f"{'/'.join(map(str, error.absolute_path)) or '(top)'}: {error.message}"
        for error in VALIDATORS[kind].iter_errors(message)
    ]


def check_server_message(message):
    """Raises AssertionError unless message is a valid server message."""
    if not isinstance(message, dict) or message.get("type") not in SERVER_MESSAGE_TYPES:
        raise AssertionError(f"not a server message: {message!r}")
    errors = schema_errors(message)
    if errors:
        raise AssertionError(
            f"{message['type']} violates docs/protocol/{message['type']}.schema.json: "
            + "; ".join(errors) + f"\nmessage: {json.dumps(message)[:2000]}")


def strict_json(text):
    """json.loads that refuses NaN and Infinity, which JSON does not have."""
    def refuse(constant):
        raise ValueError(f"{constant} is not JSON")
    return json.loads(text, parse_constant=refuse)


# --- images --------------------------------------------------------------------


def decode_jpeg(data, width=None, height=None):
    """The JPEG's pixels as an (h, w, 3) uint8 array; asserts its format and size."""
    image = Image.open(io.BytesIO(data))
    if image.format != "JPEG":
        raise AssertionError(f"not a JPEG but {image.format}")
    if width is not None and image.size != (width, height):
        raise AssertionError(f"JPEG is {image.size[0]}x{image.size[1]}, asked {width}x{height}")
    return numpy.asarray(image.convert("RGB"))


def psnr(a, b):
    """Peak signal-to-noise ratio of two uint8 images of one shape, in dB."""
    error = numpy.mean((a.astype(numpy.float64) - b.astype(numpy.float64)) ** 2)
    return 10 * math.log10(255 ** 2 / max(error, 1e-12))


def orbited(camera, degrees):
    """`camera` (a protocol camera, z up) orbited about z by `degrees`."""
    a = math.radians(degrees)
    x, y, z = camera["eye"]
    return dict(camera, eye=[x * math.cos(a) - y * math.sin(a),
                             x * math.sin(a) + y * math.cos(a), z])


def verbose(text):
    """Prints a measured value even when its check passes (MARION_TEST_VERBOSE=1),
    so that thresholds can be seen not to be too loose."""
    if os.environ.get("MARION_TEST_VERBOSE"):
        print(f"    {text}", file=sys.stderr)


def pixel_difference(a, b, tolerance=5):
    """The fraction of pixels with a channel differing by more than tolerance."""
    if a.shape != b.shape:
        return 1.0
    delta = numpy.abs(a.astype(numpy.int16) - b.astype(numpy.int16)).max(axis=2)
    return float((delta > tolerance).mean())


# --- presets of the built-in cell -------------------------------------------------

# Two view presets of the built-in cell and a story timing them, for the
# tests that author, play or render stories (docs/stories.md); derive
# variants with dict(OVERVIEW_VIEW, name=...), never edit these.
OVERVIEW_VIEW = {"name": "overview",
                 "camera": {"eye": [0, -30, 12], "target": [0, 0, 0], "up": [0, 0, 1],
                            "fov_deg": 40},
                 "parameters": {}}
NUCLEUS_VIEW = {"name": "nucleus",
                "camera": {"eye": [22, 0, 6], "target": [0, 0, 0], "up": [0, 0, 1],
                           "fov_deg": 30},
                "parameters": {"membrane.visible": False}}
# 4 s: overview held 1 s, 2 s to the nucleus, held 1 s.
TOUR_STORY = {"name": "tour", "steps": [
    {"preset": "overview", "hold": 1.0},
    {"preset": "nucleus", "transition": 2.0, "easing": "linear", "hold": 1.0}]}


def write_preset(folder, file_name, content):
    """Writes one file of a presets folder (a dict as JSON, or text as is)
    whole and renames it into place, as an editor saves."""
    path = os.path.join(folder, file_name)
    with open(path + ".tmp", "w") as out:
        out.write(content if isinstance(content, str) else json.dumps(content))
    os.replace(path + ".tmp", path)


def write_presets(folder, *items):
    """Writes each preset or story as NAME.json into `folder`."""
    for item in items:
        write_preset(folder, f"{item['name']}.json", item)


def authored(http, method, path, token, body=None, headers=None):
    """(status, headers, JSON or raw bytes) of one request with the author
    token through `http` (MarionServer.http or the like); a dict body goes
    as JSON."""
    sent = {"Authorization": f"Bearer {token}"} if token else {}
    sent.update(headers or {})
    if body is not None and not isinstance(body, bytes):
        body = (body if isinstance(body, str) else json.dumps(body)).encode()
        sent.setdefault("Content-Type", "application/json")
    status, answer_headers, raw = http(method, path, sent, body)
    if raw.strip() and "json" in answer_headers.get("content-type", ""):
        return status, answer_headers, json.loads(raw)
    return status, answer_headers, raw


# --- the server process ----------------------------------------------------------


def write_web_root(folder):
    """A small web root: index.html, app.js, style.css, a sub-folder without an
    index, and a secret next to (outside) the root that must never be served."""
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "index.html").write_text(
        "<!doctype html><title>marion test</title><script src=app.js></script>"
        "<!-- index-marker-5f1d -->\n")
    (folder / "app.js").write_text("console.log('app-marker-81c2');\n")
    (folder / "style.css").write_text("body { color: #123456; } /* style-marker-0b7e */\n")
    (folder / "sub").mkdir(exist_ok=True)
    (folder / "sub" / "inner.txt").write_text("inner-marker-77aa\n")
    secret = folder.parent / "secret.txt"
    secret.write_text("secret-marker-d00d\n")
    link = folder / "link.txt"
    if not link.exists():
        link.symlink_to(secret)
    return folder


def die_with_parent():
    """Runs in the child before exec: a test killed by ctest's timeout takes
    its server with it (Linux's PR_SET_PDEATHSIG) instead of leaving it running."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class MarionServer:
    """One marion-server process on a free loopback port.

    start() waits for the `listening on http://HOST:PORT` line and for /readyz
    to answer 200; stop() sends SIGTERM and returns the exit code. Everything
    the server writes to stderr is kept for failure messages."""

    def __init__(self, extra_args=(), env=None, web_root=None, workers=1):
        if SERVER is None:
            raise RuntimeError("marion_server.main() was not called (no --server PATH)")
        self._tmp = tempfile.TemporaryDirectory(prefix="marion-server-test-")
        self.web_root = pathlib.Path(web_root) if web_root else write_web_root(
            pathlib.Path(self._tmp.name) / "web")
        self.args = [SERVER, "--port", "0", "--host", "127.0.0.1", "--workers", str(workers),
                     "--web-root", str(self.web_root)]
        if "--log-level" not in extra_args:
            self.args += ["--log-level", "warn"]
        if "--balancer" not in extra_args:
            # The default cost balancer times a cost table at start-up (about
            # a minute on llvmpipe); with one worker there is nothing to balance.
            self.args += ["--balancer", "least-queue"]
        if "--frame-cache-mb" not in extra_args:
            # Every render rendered: the tests of rendering, pacing and
            # balancing count on it. test_frame_cache.py, test_tours.py and
            # the benchmarks turn the cache on (the server's default).
            self.args += ["--frame-cache-mb", "0"]
        self.args += list(extra_args)
        self.env = dict(os.environ)
        self.env.pop("MARION_OPERATOR_TOKEN", None)
        self.env.pop("MARION_AUTHOR_TOKEN", None)
        self.env.update(env or {})
        self.process = None
        self.host = None
        self.port = None
        self._stderr = []
        self._stdout = []
        self._lines = queue.Queue()
        self._readers = []

    # The stream readers run in threads so that a chatty server never blocks
    # on a full pipe.
    def _read_stdout(self):
        for line in self.process.stdout:
            self._stdout.append(line)
            self._lines.put(line)
        self._lines.put(None)

    def _read_stderr(self):
        for line in self.process.stderr:
            self._stderr.append(line)

    def output(self):
        """What the server wrote so far, for a failure message."""
        text = "".join(self._stdout[-50:]) + "".join(self._stderr[-200:])
        return f"\n--- server output ({' '.join(self.args)}) ---\n{text}--- end ---"

    def start(self):
        self.process = subprocess.Popen(
            self.args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            env=self.env, text=True, errors="replace", preexec_fn=die_with_parent)
        self._readers = [threading.Thread(target=self._read_stdout, daemon=True),
                         threading.Thread(target=self._read_stderr, daemon=True)]
        for thread in self._readers:
            thread.start()
        deadline = time.monotonic() + scaled(STARTUP_TIMEOUT_S)
        while self.port is None:
            left = deadline - time.monotonic()
            try:
                line = self._lines.get(timeout=max(left, 0.01))
            except queue.Empty:
                self.kill()
                raise AssertionError(
                    f"no 'listening on http://HOST:PORT' line within "
                    f"{scaled(STARTUP_TIMEOUT_S):.0f} s" + self.output())
            if line is None:
                code = self.process.wait()
                raise AssertionError(
                    f"server exited with {code} before listening" + self.output())
            match = LISTENING.search(line)
            if match:
                self.host = match.group(1).strip("[]")
                self.port = int(match.group(2))
        while True:
            try:
                status, _, _ = self.http("GET", "/readyz", timeout=5)
                if status == 200:
                    break
                if status != 503:
                    raise AssertionError(
                        f"/readyz answered {status} while starting" + self.output())
            except OSError:
                pass
            if self.process.poll() is not None:
                raise AssertionError(
                    f"server exited with {self.process.returncode} before ready" + self.output())
            if time.monotonic() > deadline:
                self.kill()
                raise AssertionError("/readyz did not turn 200 in time" + self.output())
            time.sleep(0.1)
        return self

    @property
    def ws_url(self):
        return f"ws://{self.host}:{self.port}/ws"

    def signal(self, signum=signal.SIGTERM):
        self.process.send_signal(signum)

    def wait(self, timeout=None):
        """The exit code, or None when the process is still running after timeout."""
        try:
            return self.process.wait(timeout=scaled(timeout or STOP_TIMEOUT_S))
        except subprocess.TimeoutExpired:
            return None

    def kill(self):
        if self.process and self.process.poll() is None:
            self.process.kill()
            self.process.wait()

    def stop(self):
        """SIGTERM, then the exit code (None and SIGKILL if it did not exit in time)."""
        if self.process is None:
            return None
        if self.process.poll() is None:
            self.signal(signal.SIGTERM)
        code = self.wait()
        if code is None:
            self.kill()
        for thread in self._readers:
            thread.join(timeout=5)  # the last lines, for output()
        self.process.stdout.close()
        self.process.stderr.close()
        self._tmp.cleanup()
        return code

    def assert_stops_cleanly(self):
        code = self.stop()
        if code != 0:
            raise AssertionError(
                f"SIGTERM: expected exit code 0 within {scaled(STOP_TIMEOUT_S):.0f} s, got "
                f"{'no exit (killed)' if code is None else code}" + self.output())

    # --- HTTP ------------------------------------------------------------------

    def http(self, method, path, headers=None, body=None, timeout=10):
        """(status, headers with lower-case names, body bytes) of one request;
        the path is sent exactly as given, without normalisation."""
        return request(http.client.HTTPConnection(self.host, self.port, timeout=scaled(timeout)),
                       method, path, headers, body)

    def get_json(self, path):
        status, headers, body = self.http("GET", path)
        if status != 200:
            raise AssertionError(f"GET {path}: {status} {body[:200]!r}")
        if "json" not in headers.get("content-type", ""):
            raise AssertionError(f"GET {path}: Content-Type {headers.get('content-type')!r}")
        return strict_json(body.decode())

    def metrics(self):
        status, headers, body = self.http("GET", "/metrics")
        if status != 200:
            raise AssertionError(f"GET /metrics: {status}")
        return parse_prometheus(body.decode()), headers

    def upgrade_status(self, path="/ws", origin=None, headers=None, timeout=10):
        """(status, body) of a WebSocket upgrade request made by hand, so that a
        refusal's body can be read (empty after a 101); headers (a Host of
        its own, a proxy's X-Forwarded-*) are added to the upgrade's."""
        fields = {"Host": f"{self.host}:{self.port}", "Upgrade": "websocket",
                  "Connection": "Upgrade", "Sec-WebSocket-Version": "13",
                  "Sec-WebSocket-Key": base64.b64encode(os.urandom(16)).decode()}
        if origin is not None:
            fields["Origin"] = origin
        fields.update(headers or {})
        request = f"GET {path} HTTP/1.1\r\n" + "".join(
            f"{name}: {value}\r\n" for name, value in fields.items()) + "\r\n"
        with socket.create_connection((self.host, self.port), timeout=scaled(timeout)) as sock:
            sock.sendall(request.encode())
            data = b""
            while b"\r\n\r\n" not in data:
                chunk = sock.recv(4096)
                if not chunk:
                    raise AssertionError(f"connection closed during the upgrade: {data!r}")
                data += chunk
            head, _, body = data.partition(b"\r\n\r\n")
            status = int(head.split(b" ", 2)[1])
            if status == 101:
                return status, b""
            length = re.search(rb"(?im)^content-length:\s*(\d+)", head)
            while length and len(body) < int(length.group(1)):
                chunk = sock.recv(4096)
                if not chunk:
                    break
                body += chunk
            return status, body

    def wait_until(self, predicate, timeout, what):
        """Polls predicate() until true; fails naming what after timeout seconds."""
        deadline = time.monotonic() + scaled(timeout)
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what}" + self.output())
            time.sleep(0.05)

    def render_requests(self):
        """Render messages the server has read so far (/metrics)."""
        families, _ = self.metrics()
        return families["marion_render_requests_total"].value()

    def wait_until_read(self, count, since, timeout=30):
        """Waits until the server has read count render messages more than
        since (an earlier render_requests()): they are queued, not in flight
        on the wire."""
        self.wait_until(lambda: self.render_requests() >= since + count, timeout,
                        f"the server to read {count} render message(s)")

    def wait_idle(self, timeout=30):
        """Waits until no WebSocket is open and no render is queued or running
        (per /api/status), so that counters read by the next test are its own."""
        def idle():
            status = self.get_json("/api/status")
            return status["connections"] == 0 and all(w["load"] == 0 for w in status["workers"])
        self.wait_until(idle, timeout, "no connections and no load in /api/status")


# --- WebSocket client ----------------------------------------------------------------


class Client:
    """A WebSocket client on one connection. Every text message received is
    parsed strictly and validated against its schema; a frame must be followed
    at once by one binary message of its `bytes` length."""

    def __init__(self, ws):
        self.ws = ws
        # Unasked "schema" and "views" messages that arrived while render()
        # or hello() waited for their answer (a reload may push them at any
        # time, docs/protocol.md), oldest first; take_pushed() hands them out.
        self.pushed = []
        # Reprojected frames recv_answer() passed over: (message, jpeg).
        self.provisional = []

    @classmethod
    async def connect(cls, url, origin=None, max_size=2 ** 26, **kwargs):
        ws = await websockets.connect(
            url, origin=origin, max_size=max_size, compression=None, ping_interval=None,
            open_timeout=scaled(20), close_timeout=scaled(10), **kwargs)
        return cls(ws)

    async def send_json(self, message):
        await self.ws.send(json.dumps(message))

    async def send(self, data):
        await self.ws.send(data)

    async def recv(self, timeout=ANSWER_TIMEOUT_S):
        """The next message, text (str) or binary (bytes)."""
        return await asyncio.wait_for(self.ws.recv(), scaled(timeout))

    async def recv_message(self, timeout=ANSWER_TIMEOUT_S):
        """The next message, which must be a valid server text message. A frame
        comes back with its JPEG: (message, jpeg bytes or None)."""
        data = await self.recv(timeout)
        if isinstance(data, bytes):
            raise AssertionError(f"binary message of {len(data)} bytes where text was expected")
        message = strict_json(data)
        check_server_message(message)
        jpeg = None
        if message["type"] == "frame":
            jpeg = await self.recv(timeout)
            if not isinstance(jpeg, bytes):
                raise AssertionError(f"text {jpeg[:200]!r} where the frame's JPEG was expected")
            if len(jpeg) != message["bytes"]:
                raise AssertionError(
                    f"frame says {message['bytes']} bytes, binary message has {len(jpeg)}")
        return message, jpeg

    async def render(self, id, width=160, height=90, timeout=ANSWER_TIMEOUT_S, **fields):
        """Sends one render and returns its answer (message, jpeg or None); the
        answer must carry the render's id."""
        await self.send_json({"type": "render", "id": id, "width": width, "height": height,
                              **fields})
        message, jpeg = await self.recv_answer(timeout)
        if message.get("id") != id:
            raise AssertionError(f"render {id}: answer for id {message.get('id')}: {message}")
        return message, jpeg

    async def frame(self, id, width=160, height=90, **fields):
        """Renders and asserts a frame came back; returns (message, pixels, jpeg)."""
        message, jpeg = await self.render(id, width, height, **fields)
        if message["type"] != "frame":
            raise AssertionError(f"render {id}: expected a frame, got {message}")
        if (message["width"], message["height"]) != (width, height):
            raise AssertionError(f"render {id}: frame is {message['width']}x{message['height']}")
        return message, decode_jpeg(jpeg, width, height), jpeg

    async def recv_answer(self, timeout=ANSWER_TIMEOUT_S, provisional=False):
        """recv_message(), keeping unasked schema and views messages aside,
        and reprojected frames too unless `provisional` (each is followed by
        the exact frame of its id, or by "dropped"): they go to
        self.provisional, oldest first."""
        while True:
            message, jpeg = await self.recv_message(timeout)
            if message["type"] == "frame" and message.get("cache") == "reprojected" \
                    and not provisional:
                self.provisional.append((message, jpeg))
                continue
            if message["type"] not in UNASKED_MESSAGE_TYPES:
                return message, jpeg
            self.pushed.append(message)

    def take_pushed(self, kind):
        """The oldest unasked message of type `kind` kept aside, or None."""
        for index, message in enumerate(self.pushed):
            if message["type"] == kind:
                return self.pushed.pop(index)
        return None

    async def hello(self):
        await self.send_json({"type": "hello"})
        message, _ = await self.recv_answer()
        if message["type"] != "welcome":
            raise AssertionError(f"hello: expected welcome, got {message}")
        return message

    async def wait_closed(self, timeout=ANSWER_TIMEOUT_S):
        """Reads (validating) until the server closes; returns (code, reason, messages)."""
        messages = []
        deadline = time.monotonic() + scaled(timeout)
        try:
            while True:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"connection still open after {scaled(timeout):.0f} s")
                messages.append(await self.recv_message(left / TIME_SCALE))
        except websockets.ConnectionClosed:
            pass
        return self.ws.close_code, self.ws.close_reason, messages

    async def close(self):
        await self.ws.close()

    @property
    def open(self):
        return self.ws.open


async def connection_refusal(url, origin=None):
    """The HTTP status with which the upgrade is refused, or None if it is accepted."""
    try:
        ws = await websockets.connect(url, origin=origin, compression=None, ping_interval=None,
                                      open_timeout=scaled(20))
    except websockets.InvalidStatusCode as error:
        return error.status_code
    await ws.close()
    return None


# --- a raw WebSocket that never reads ----------------------------------------------------


def raw_ws_frame(opcode, payload):
    """One final, masked client frame."""
    header = bytes([0x80 | opcode])
    length = len(payload)
    if length < 126:
        header += bytes([0x80 | length])
    elif length < 65536:
        header += bytes([0x80 | 126]) + struct.pack("!H", length)
    else:
        header += bytes([0x80 | 127]) + struct.pack("!Q", length)
    mask = os.urandom(4)
    masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    return header + mask + masked


def raw_ws_connect(host, port, path="/ws", receive_buffer=4096, timeout=20):
    """A TCP socket after a WebSocket handshake on it, with a small receive
    buffer (set before connecting, so the window stays small); returns the
    socket and any bytes read past the handshake."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
    sock.settimeout(scaled(timeout))
    sock.connect((host, port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                  f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                  "Sec-WebSocket-Version: 13\r\n\r\n").encode())
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(4096)
        if not chunk:
            raise AssertionError(f"connection closed during the handshake: {data!r}")
        data += chunk
    head, _, rest = data.partition(b"\r\n\r\n")
    if not head.startswith(b"HTTP/1.1 101"):
        raise AssertionError(f"handshake refused: {head!r}")
    return sock, rest


def raw_ws_take_frames(buffer):
    """Takes every complete server frame off the front of `buffer` (a
    bytearray): a list of (opcode, payload)."""
    frames = []
    while len(buffer) >= 2:
        opcode = buffer[0] & 0x0F
        length = buffer[1] & 0x7F
        offset = 2
        if length == 126:
            if len(buffer) < 4:
                break
            length = struct.unpack("!H", buffer[2:4])[0]
            offset = 4
        elif length == 127:
            if len(buffer) < 10:
                break
            length = struct.unpack("!Q", buffer[2:10])[0]
            offset = 10
        if len(buffer) < offset + length:
            break
        frames.append((opcode, bytes(buffer[offset:offset + length])))
        del buffer[:offset + length]
    return frames


def raw_ws_read_close(sock, pending=b"", timeout=30):
    """Reads server frames until a close frame; returns (close code, reason,
    number of data frames skipped). None for the code if the connection ended
    without a close frame."""
    buffer = bytearray(pending)
    frames = 0
    deadline = time.monotonic() + scaled(timeout)
    while True:
        for opcode, payload in raw_ws_take_frames(buffer):
            if opcode == 0x8:
                code = struct.unpack("!H", payload[:2])[0] if len(payload) >= 2 else None
                return code, payload[2:].decode(errors="replace"), frames
            frames += 1
        left = deadline - time.monotonic()
        if left <= 0:
            raise AssertionError(f"no close frame within {scaled(timeout):.0f} s "
                                 f"({frames} data frames read)")
        sock.settimeout(left)
        try:
            chunk = sock.recv(1 << 20)
        except socket.timeout:
            continue  # the deadline check above reports it
        except ConnectionResetError:
            return None, "connection reset", frames
        if not chunk:
            return None, "connection ended without a close frame", frames
        buffer += chunk


def raw_ws_read_messages(sock, pending=b"", quiet_s=1.0):
    """Reads server frames until none has come for `quiet_s`: the messages,
    text ones parsed as JSON and binary ones as bytes, in order."""
    buffer = bytearray(pending)
    messages = []
    sock.settimeout(scaled(quiet_s))
    while True:
        for opcode, payload in raw_ws_take_frames(buffer):
            if opcode == 0x1:
                messages.append(strict_json(payload.decode()))
            elif opcode == 0x2:
                messages.append(payload)
        try:
            chunk = sock.recv(1 << 20)
        except socket.timeout:
            return messages
        if not chunk:
            return messages
        buffer += chunk


# --- Prometheus text format 0.0.4 ------------------------------------------------------------

METRIC_NAME = r"[a-zA-Z_:][a-zA-Z0-9_:]*"
LABEL_NAME = r"[a-zA-Z_][a-zA-Z0-9_]*"
SAMPLE = re.compile(rf"^({METRIC_NAME})(?:\{{(.*)\}})?[ \t]+(\S+)(?:[ \t]+(-?\d+))?[ \t]*$")
LABEL = re.compile(rf'[ \t]*({LABEL_NAME})[ \t]*=[ \t]*"((?:[^"\\\n]|\\[\\"n])*)"[ \t]*(,|$)')
METRIC_TYPES = ("counter", "gauge", "histogram", "summary", "untyped")


class MetricFamily:
    def __init__(self, name):
        self.name = name
        self.type = None
        self.help = None
        self.samples = []  # (sample name, labels dict, value)

    def value(self, name=None, **labels):
        """The one sample of that name (default: the family's) with exactly those labels."""
        name = name or self.name
        found = [v for n, l, v in self.samples if n == name and l == labels]
        if len(found) != 1:
            raise AssertionError(f"{name}{labels}: {len(found)} samples in {self.samples}")
        return found[0]

    def total(self, name=None):
        """The sum over all label sets of a sample name (default: the family's)."""
        name = name or self.name
        return sum(v for n, _, v in self.samples if n == name)


def parse_value(text):
    if text in ("+Inf", "Inf"):
        return math.inf
    if text == "-Inf":
        return -math.inf
    if text == "NaN":
        return math.nan
    if not re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?", text):
        raise ValueError(f"not a sample value: {text!r}")
    return float(text)


def parse_labels(text, line):
    labels = {}
    position = 0
    while position < len(text):
        match = LABEL.match(text, position)
        if not match:
            raise ValueError(f"bad labels in {line!r}")
        name, value = match.group(1), match.group(2)
        if name in labels:
            raise ValueError(f"label {name} twice in {line!r}")
        labels[name] = (value.replace("\\n", "\n").replace('\\"', '"').replace("\\\\", "\\"))
        position = match.end()
    return labels


def family_of(sample_name, families):
    """The family a sample belongs to: its own name, or a histogram's or
    summary's with the suffix _bucket, _sum or _count removed."""
    for suffix in ("_bucket", "_sum", "_count"):
        if sample_name.endswith(suffix):
            base = sample_name[:-len(suffix)]
            if base in families and families[base].type in ("histogram", "summary"):
                return base
    return sample_name


def parse_prometheus(text):
    """Parses the Prometheus text exposition format 0.0.4 strictly: returns
    {family name: MetricFamily}; raises ValueError on anything the format does
    not allow (a TYPE after its samples or twice, a family's samples not
    together, bad names, labels or values, duplicate samples, histograms whose
    buckets are not cumulative or lack le="+Inf" equal to _count, or no _sum)."""
    if text and not text.endswith("\n"):
        raise ValueError("the exposition does not end with a line feed")
    families = {}
    finished = set()  # families whose samples are over
    current = None
    seen = set()
    for line in text.split("\n")[:-1] if text else []:
        if line.startswith("#"):
            parts = line.split(None, 3)
            if len(parts) >= 3 and parts[1] in ("HELP", "TYPE"):
                name = parts[2]
                if not re.fullmatch(METRIC_NAME, name):
                    raise ValueError(f"bad metric name in {line!r}")
                family = families.setdefault(name, MetricFamily(name))
                if name in finished or (family.samples and parts[1] == "TYPE"):
                    raise ValueError(f"{parts[1]} for {name} after its samples: {line!r}")
                if parts[1] == "TYPE":
                    if family.type is not None:
                        raise ValueError(f"second TYPE for {name}")
                    if len(parts) != 4 or parts[3] not in METRIC_TYPES:
                        raise ValueError(f"bad TYPE line {line!r}")
                    family.type = parts[3]
                else:
                    if family.help is not None:
                        raise ValueError(f"second HELP for {name}")
                    family.help = parts[3] if len(parts) == 4 else ""
                if current is not None and current != name:
                    finished.add(current)
                current = name
            continue  # other comments are allowed
        if not line.strip():
            continue
        match = SAMPLE.match(line)
        if not match:
            raise ValueError(f"not a sample line: {line!r}")
        sample_name, label_text, value_text = match.group(1), match.group(2), match.group(3)
        labels = parse_labels(label_text or "", line)
        value = parse_value(value_text)
        name = family_of(sample_name, families)
        family = families.setdefault(name, MetricFamily(name))
        if name in finished:
            raise ValueError(f"samples of {name} are not together: {line!r}")
        if current is not None and current != name:
            finished.add(current)
        current = name
        key = (sample_name, tuple(sorted(labels.items())))
        if key in seen:
            raise ValueError(f"duplicate sample {line!r}")
        seen.add(key)
        family.samples.append((sample_name, labels, value))
    for family in families.values():
        if family.type is None:
            family.type = "untyped"
        if family.type == "counter":
            for sample_name, labels, value in family.samples:
                if sample_name != family.name or not value >= 0:
                    raise ValueError(f"counter {family.name}: bad sample {sample_name} {value}")
        if family.type == "histogram":
            check_histogram(family)
    return families


def check_histogram(family):
    groups = {}
    for sample_name, labels, value in family.samples:
        suffix = sample_name[len(family.name):]
        if suffix not in ("_bucket", "_sum", "_count"):
            raise ValueError(f"histogram {family.name}: stray sample {sample_name}")
        others = dict(labels)
        le = others.pop("le", None)
        if (suffix == "_bucket") != (le is not None):
            raise ValueError(f"histogram {family.name}: le on {sample_name} {labels}")
        group = groups.setdefault(tuple(sorted(others.items())), {"buckets": []})
        if suffix == "_bucket":
            group["buckets"].append((parse_value(le), value))
        else:
            group[suffix] = value
    if not groups:
        raise ValueError(f"histogram {family.name} has no samples")
    for key, group in groups.items():
        buckets = sorted(group["buckets"])
        if not buckets or buckets[-1][0] != math.inf:
            raise ValueError(f"histogram {family.name}{dict(key)}: no le=\"+Inf\" bucket")
        if "_count" not in group or "_sum" not in group:
            raise ValueError(f"histogram {family.name}{dict(key)}: no _count or _sum")
        counts = [count for _, count in buckets]
        if counts != sorted(counts):
            raise ValueError(
                f"histogram {family.name}{dict(key)}: buckets not cumulative {buckets}")
        if buckets[-1][1] != group["_count"]:
            raise ValueError(f"histogram {family.name}{dict(key)}: +Inf bucket "
                             f"{buckets[-1][1]} != _count {group['_count']}")


# --- running ------------------------------------------------------------------


def sanitizer_of(path):
    """"asan", "tsan" or None: the sanitizer the binary at path was built with."""
    try:
        with open(path, "rb") as binary:
            data = binary.read()
    except OSError:
        return None
    if b"__tsan_init" in data:
        return "tsan"
    if b"__asan_init" in data:
        return "asan"
    return None


def request(connection, method, path, headers=None, body=None):
    """(status, headers with lower-case names, body bytes) of one request on
    `connection` (closed after it); the path is sent exactly as given."""
    try:
        connection.putrequest(method, path, skip_accept_encoding=True)
        for name, value in (headers or {}).items():
            connection.putheader(name, value)
        if body is not None:
            connection.putheader("Content-Length", str(len(body)))
        connection.endheaders(body)
        response = connection.getresponse()
        data = response.read()
        return (response.status, {k.lower(): v for k, v in response.getheaders()}, data)
    finally:
        connection.close()


# How much slower than a release build each sanitizer runs the server here.
SANITIZER_TIME_SCALE = {"asan": "4", "tsan": "6"}


def main():
    """unittest.main() for a server test module: takes --server PATH off argv."""
    global SERVER, TIME_SCALE
    argv = list(sys.argv)
    if "--server" in argv:
        index = argv.index("--server")
        SERVER = argv[index + 1]
        del argv[index:index + 2]
    else:
        SERVER = os.environ.get("MARION_SERVER")
    if not SERVER or not os.access(SERVER, os.X_OK):
        print(f"usage: {argv[0]} --server PATH [unittest options] (got {SERVER!r})",
              file=sys.stderr)
        sys.exit(2)
    default_scale = SANITIZER_TIME_SCALE.get(sanitizer_of(SERVER), "1")
    TIME_SCALE = float(os.environ.get("MARION_TEST_TIME_SCALE", default_scale))
    unittest.main(argv=argv, verbosity=2)


def eventually(check, timeout=5):
    """Runs check() until it stops raising AssertionError, at most timeout
    seconds; for server state that is updated just after an answer is sent
    (counters, loads). Returns check()'s result."""
    deadline = time.monotonic() + scaled(timeout)
    while True:
        try:
            return check()
        except AssertionError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)


class ServerTestCase(unittest.IsolatedAsyncioTestCase):
    """A test case with a server: each class with SERVER_ARGS (a sequence)
    starts its own in setUpClass, and tearDownClass asserts that SIGTERM makes
    it exit 0. Classes with SERVER_ARGS = None share the server a module's
    setUpModule stored in `server`."""

    SERVER_ARGS = ()
    SERVER_ENV = {}
    server = None
    _next_id = 0

    @classmethod
    def setUpClass(cls):
        cls._owns_server = cls.SERVER_ARGS is not None
        if cls._owns_server:
            cls.server = MarionServer(cls.SERVER_ARGS, cls.SERVER_ENV).start()

    @classmethod
    def tearDownClass(cls):
        if cls._owns_server and cls.server is not None:
            server, cls.server = cls.server, None
            server.assert_stops_cleanly()

    def next_id(self):
        """A fresh render id, unique within the process."""
        ServerTestCase._next_id += 1
        return ServerTestCase._next_id

    async def connect(self, **kwargs):
        client = await Client.connect(self.server.ws_url, **kwargs)
        self._clients.append(client)
        return client

    async def asyncSetUp(self):
        self._clients = []

    async def asyncTearDown(self):
        for client in self._clients:
            if client.open:
                await client.close()

    def eventually(self, check, timeout=5):
        """See eventually() above."""
        return eventually(check, timeout)

    def fail_with_output(self, message):
        self.fail(message + self.server.output())
