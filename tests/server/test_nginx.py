#!/usr/bin/python3
"""nginx in front of several marion-server instances, with the shipped
deploy/nginx/marion.conf: WebSockets through the proxy get welcomes and
frames, least_conn spreads them over the instances, health and the web
client's files go through, operator actions and large bodies are refused;
and when one instance stops (SIGTERM), its connections are closed with 1001
through the proxy while new clients are served by the other.

The shipped file is an http-level include (Debian's conf.d). The test writes
what Debian's nginx.conf would supply around it (events, http, logs and
temporary folders under a temporary prefix) and includes the shipped file
with only the `server` lines of `upstream marion` and the `listen` line
replaced: the instances it started, and a free loopback port. Skipped when
/usr/sbin/nginx is absent.

    /usr/bin/python3 tests/server/test_nginx.py --server build/release/server/marion-server
"""
import asyncio
import ctypes
import os
import pathlib
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
import unittest

import marion_server
from marion_server import ROOT, Client, MarionServer, decode_jpeg, scaled, verbose

NGINX = pathlib.Path("/usr/sbin/nginx")
SHIPPED = ROOT / "deploy" / "nginx" / "marion.conf"
NGINX_START_TIMEOUT_S = 20.0
NGINX_STOP_TIMEOUT_S = 10.0


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


SERVER_LINE = re.compile(r"^([ \t]*)server[ \t]+\S+([^;\n]*);[ \t]*\n", re.M)


def loopback_config(text, instances, port):
    """The shipped configuration with the active `server` lines of `upstream
    marion` replaced by one per instance (host, port), with the parameters
    of the first shipped line, and its one `listen` line by 127.0.0.1:port."""
    upstream = re.search(r"^upstream marion \{\n(.*?)^\}", text, re.M | re.S)
    if not upstream:
        raise AssertionError(f"{SHIPPED}: no `upstream marion {{ ... }}` block")
    body = upstream.group(1)
    servers = list(SERVER_LINE.finditer(body))
    if len(servers) < 2:
        raise AssertionError(f"{SHIPPED}: the upstream has {len(servers)} server lines, not "
                             "one per instance")
    indent, parameters = servers[0].group(1), servers[0].group(2)
    lines = "".join(f"{indent}server {host}:{p}{parameters};\n" for host, p in instances)
    first = servers[0].start()
    body = re.sub(SERVER_LINE, lambda m: lines if m.start() == first else "", body)
    text = text[:upstream.start(1)] + body + text[upstream.end(1):]
    text, listens = re.subn(r"^([ \t]*)listen[ \t]+[^;\n]+;", rf"\g<1>listen 127.0.0.1:{port};",
                            text, flags=re.M)
    if listens != 1:
        raise AssertionError(f"{SHIPPED}: {listens} active listen lines, expected one")
    return text


def nginx_lacks(module):
    """Whether nginx was built without that module (its temp path directive
    would then be unknown)."""
    try:
        flags = subprocess.run([str(NGINX), "-V"], capture_output=True, text=True,
                               timeout=10).stderr
    except (OSError, subprocess.SubprocessError):
        return False
    return f"--without-http_{module}_module" in flags


def nginx_main_config(prefix, include):
    """What Debian's /etc/nginx/nginx.conf supplies around conf.d/*.conf, with
    every path under prefix (no user directive: as root the workers run as
    nobody, which is why the prefix is world-readable)."""
    temp = ["client_body_temp_path", "proxy_temp_path"] + [
        f"{module}_temp_path" for module in ("fastcgi", "uwsgi", "scgi")
        if not nginx_lacks(module)]
    paths = "".join(f"    {directive} {prefix}/{directive.replace('_path', '')};\n"
                    for directive in temp)
    return (f"worker_processes 1;\n"
            f"events {{\n    worker_connections 256;\n}}\n"
            f"http {{\n"
            f"    access_log {prefix}/access.log;\n"
            f"{paths}"
            f"    include {include};\n"
            f"}}\n")


def die_with_parent_gracefully():
    """Before exec: a test killed by ctest's timeout sends nginx's master
    SIGTERM (its fast shutdown, which takes the workers along) rather than
    SIGKILL, which would leave the workers running."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Nginx:
    """nginx from the shipped configuration on a free loopback port, in front
    of the given MarionServers. Its HTTP helpers are MarionServer's."""

    http = MarionServer.http
    get_json = MarionServer.get_json

    def __init__(self, instances):
        self._tmp = tempfile.TemporaryDirectory(prefix="marion-nginx-test-")
        self.prefix = pathlib.Path(self._tmp.name)
        os.chmod(self.prefix, 0o755)
        self.instances = instances
        self.host = "127.0.0.1"
        self.port = None
        self.process = None
        self.args = None
        self.error_log = self.prefix / "error.log"
        self.stderr_path = self.prefix / "stderr.log"

    @property
    def ws_url(self):
        return f"ws://{self.host}:{self.port}/ws"

    def configure(self, port):
        site = loopback_config(SHIPPED.read_text(),
                               [(i.host, i.port) for i in self.instances], port)
        (self.prefix / "marion.conf").write_text(site)
        (self.prefix / "nginx.conf").write_text(
            nginx_main_config(self.prefix, self.prefix / "marion.conf"))
        return [str(NGINX), "-p", str(self.prefix), "-c", str(self.prefix / "nginx.conf"),
                "-g", f"daemon off; pid {self.prefix}/nginx.pid; "
                      f"error_log {self.error_log} info;"]

    def output(self):
        """nginx's stderr and error log, and the loopback configuration, for a
        failure message."""
        def read(path):
            try:
                return path.read_text(errors="replace")[-6000:]
            except OSError:
                return "(none)\n"
        return (f"\n--- nginx ({' '.join(self.args or [])}) stderr ---\n"
                f"{read(self.stderr_path)}--- nginx error.log ---\n{read(self.error_log)}"
                f"--- {self.prefix / 'marion.conf'} (from {SHIPPED}) ---\n"
                f"{read(self.prefix / 'marion.conf')}--- end ---")

    def start(self):
        for attempt in range(3):  # another process may take the free port first
            self.port = free_port()
            self.args = self.configure(self.port)
            with open(self.stderr_path, "w") as stderr:
                self.process = subprocess.Popen(
                    self.args, stdin=subprocess.DEVNULL, stdout=stderr, stderr=stderr,
                    start_new_session=True, preexec_fn=die_with_parent_gracefully)
            deadline = time.monotonic() + scaled(NGINX_START_TIMEOUT_S)
            while self.process.poll() is None:
                try:
                    with socket.create_connection((self.host, self.port), timeout=1):
                        return self
                except OSError:
                    pass
                if time.monotonic() > deadline:
                    self.kill()
                    raise AssertionError(f"nginx does not listen on {self.port} after "
                                         f"{scaled(NGINX_START_TIMEOUT_S):.0f} s" + self.output())
                time.sleep(0.05)
            if "Address already in use" not in self.output() or attempt == 2:
                break
        raise AssertionError(f"nginx exited with {self.process.returncode}" + self.output())

    def kill(self):
        """Stops nginx whatever happened: SIGTERM to the master, then SIGKILL
        to its whole process group (the workers too)."""
        if self.process is None:
            return
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=scaled(NGINX_STOP_TIMEOUT_S))
            except subprocess.TimeoutExpired:
                pass
        try:
            os.killpg(self.process.pid, signal.SIGKILL)  # workers left behind, if any
        except (ProcessLookupError, PermissionError):
            pass
        self.process.wait()

    def cleanup(self):
        self.kill()
        self._tmp.cleanup()

    def error_log_text(self):
        try:
            return self.error_log.read_text(errors="replace")
        except OSError:
            return ""


class NginxTestCase(unittest.IsolatedAsyncioTestCase):
    """Two marion-server instances and nginx in front of them, per class.
    nginx is always stopped (class cleanups run even when setUpClass fails)
    and its logs are printed after a failed or erroneous test."""

    INSTANCES = 2
    SERVER_ARGS = ()
    SERVER_ENV = {}
    ORIGIN = None  # sent by every client: what a browser on the proxy's page would send
    instances = ()
    nginx = None
    _next_id = 0

    @classmethod
    def setUpClass(cls):
        if not NGINX.exists():
            raise unittest.SkipTest(f"{NGINX} is absent (Debian: apt-get install nginx-light)")
        cls.instances = []
        for _ in range(cls.INSTANCES):
            server = MarionServer(cls.SERVER_ARGS, cls.SERVER_ENV)
            cls.addClassCleanup(server.stop)
            cls.instances.append(server.start())
        cls.nginx = Nginx(cls.instances)
        cls.addClassCleanup(cls.nginx.cleanup)
        cls.nginx.start()

    @classmethod
    def tearDownClass(cls):
        # nginx first, then every instance still running must exit 0 on SIGTERM.
        cls.nginx.kill()
        for instance in cls.instances:
            if instance.process.returncode is None:
                instance.assert_stops_cleanly()

    def run(self, result=None):
        problems = (len(result.failures) + len(result.errors)) if result is not None else 0
        outcome = super().run(result)
        if result is not None and len(result.failures) + len(result.errors) > problems:
            print(self.output(), file=sys.stderr)
        return outcome

    def output(self):
        return self.nginx.output() + "".join(i.output() for i in self.instances
                                             if i.process is not None)

    def next_id(self):
        NginxTestCase._next_id += 1
        return NginxTestCase._next_id

    async def asyncSetUp(self):
        self._clients = []
        for instance in self.instances:
            if instance.process.poll() is None:
                instance.wait_idle()

    async def asyncTearDown(self):
        for client in self._clients:
            if client.open:
                await client.close()

    async def connect(self):
        """A WebSocket through nginx."""
        client = await Client.connect(self.nginx.ws_url, origin=self.ORIGIN)
        self._clients.append(client)
        return client

    async def hello_and_frame(self, client):
        welcome = await client.hello()  # validated against welcome.schema.json
        self.assertEqual(welcome["protocol"], 1)
        message, pixels, _ = await client.frame(self.next_id())  # frame.schema.json, the JPEG
        self.assertEqual(pixels.shape, (90, 160, 3))
        return welcome, message

    def connections(self):
        """Open WebSockets per instance, asked of each instance directly."""
        return [i.get_json("/api/status")["connections"] for i in self.instances]

    def frames(self):
        return [sum(w["frames"] for w in i.get_json("/api/status")["workers"])
                for i in self.instances]

    def connections_total(self):
        return [i.metrics()[0]["marion_connections_total"].value() for i in self.instances]

    def eventually(self, check, timeout=10):
        return marion_server.eventually(check, timeout)

    async def connect_and_locate(self, count):
        """Opens count WebSockets through nginx one after another, each with a
        hello and a frame; returns them with the index of the instance that
        serves each (the one whose /api/status connection count went up)."""
        located = []
        for _ in range(count):
            before = self.connections()
            client = await self.connect()
            await self.hello_and_frame(client)

            def moved():
                now = self.connections()
                grew = [i for i, (a, b) in enumerate(zip(before, now)) if b == a + 1]
                self.assertEqual((len(grew), sum(now) - sum(before)), (1, 1),
                                 f"connections per instance {before} -> {now}")
                return grew[0]

            located.append((client, self.eventually(moved)))
        return located


class Balancing(NginxTestCase):
    # nginx passes the browser's Origin through: the instances check it as
    # they would without the proxy.
    ORIGIN = "https://cells.example.test"
    SERVER_ARGS = ("--allowed-origins", ORIGIN)

    def test_the_loopback_config_is_the_shipped_one_with_the_instances_and_port(self):
        shipped = SHIPPED.read_text()
        used = (self.nginx.prefix / "marion.conf").read_text()
        for directive in ("least_conn;", "proxy_next_upstream error timeout",
                          "proxy_http_version 1.1;", "proxy_buffering off;"):
            self.assertIn(directive, used)
        servers = re.findall(r"^\s*server\s+(\S+)\s[^;]*max_fails=\d+[^;]*fail_timeout=", used,
                             re.M)
        self.assertEqual(servers, [f"{i.host}:{i.port}" for i in self.instances])
        # Nothing else changed: the lines outside the upstream and listen are the shipped ones.
        def rest(text):
            return [line for line in text.splitlines()
                    if not re.match(r"\s*(server\s+\S+:\d+|listen)\s", line)]
        self.assertEqual(rest(used), rest(shipped))

    def test_the_shipped_file_as_is_passes_nginx_t(self):
        # The operator's variant: the shipped instances and port, unchanged
        # (nginx -t parses and checks it; it does not need port 8080 free).
        prefix = self.nginx.prefix / "as-shipped"
        prefix.mkdir(exist_ok=True)
        (prefix / "nginx.conf").write_text(nginx_main_config(prefix, SHIPPED))
        check = subprocess.run(
            [str(NGINX), "-t", "-p", str(prefix), "-c", str(prefix / "nginx.conf"),
             "-g", f"pid {prefix}/nginx.pid; error_log stderr;"],
            capture_output=True, text=True, timeout=scaled(30))
        self.assertEqual(check.returncode, 0, check.stderr)
        self.assertIn("test is successful", check.stderr)

    async def test_the_websocket_timeouts_outlast_the_servers_idle_timeout(self):
        # Else nginx cuts an idle client (1006, no close frame) before the
        # server closes it with 1000 and says why.
        ws = re.search(r"location = /ws \{(.*?)\}", SHIPPED.read_text(), re.S)
        self.assertIsNotNone(ws, "no `location = /ws` in the shipped file")
        # Directly: the server's default.
        client = await Client.connect(self.instances[0].ws_url, origin=self.ORIGIN)
        try:
            idle = (await client.hello())["limits"]["idle_timeout_s"]
        finally:
            await client.close()
        for directive in ("proxy_read_timeout", "proxy_send_timeout"):
            match = re.search(rf"{directive}\s+(\d+)s;", ws.group(1))
            self.assertIsNotNone(match, f"/ws has no {directive} in seconds")
            self.assertGreater(int(match.group(1)), idle, directive)

    async def test_websockets_through_nginx_get_frames_and_spread_over_both_instances(self):
        frames_before = self.frames()
        totals_before = self.connections_total()
        count = 4
        located = await self.connect_and_locate(count)
        per_instance = [sum(1 for _, i in located if i == n) for n in range(len(self.instances))]
        verbose(f"connections per instance: {per_instance}")
        # least_conn: with every connection held open, each instance gets its share.
        self.assertEqual(per_instance, [count // len(self.instances)] * len(self.instances),
                         "least_conn should alternate between instances with open connections")
        self.assertEqual(self.connections(), per_instance)

        def counted():
            self.assertEqual([a - b for a, b in zip(self.frames(), frames_before)], per_instance)
            self.assertEqual([a - b for a, b in zip(self.connections_total(), totals_before)],
                             per_instance)
        self.eventually(counted)
        # Every connection goes on rendering through the proxy.
        for client, _ in located:
            await client.frame(self.next_id(), 333, 211)

    async def test_the_jpeg_follows_its_frame_through_nginx(self):
        client = await self.connect()
        gaps = []
        for _ in range(5):
            await client.send_json({"type": "render", "id": self.next_id(), "width": 160,
                                    "height": 90})
            text = await client.recv()
            arrived = time.monotonic()
            jpeg = await client.recv()
            gaps.append((time.monotonic() - arrived) * 1000)
            self.assertIsInstance(text, str)
            self.assertIsInstance(jpeg, bytes)
            decode_jpeg(jpeg, 160, 90)
        gaps.sort()
        verbose(f"ms between frame and JPEG through nginx: {[round(g, 1) for g in gaps]}")
        self.assertLess(gaps[2], scaled(20), f"ms between frame and JPEG: {gaps}")

    async def test_health_status_and_files_through_nginx(self):
        status, _, body = self.nginx.http("GET", "/healthz")
        self.assertEqual((status, body.strip()), (200, b"ok"))
        status, _, body = self.nginx.http("GET", "/readyz")
        self.assertEqual(status, 200, body)
        status = self.nginx.get_json("/api/status")
        self.assertEqual(status["protocol"], 1)
        self.assertIs(status["ready"], True)
        status, headers, body = self.nginx.http("GET", "/")
        self.assertEqual(status, 200)
        self.assertTrue(headers.get("content-type", "").startswith("text/html"), headers)
        self.assertEqual(body, (self.instances[0].web_root / "index.html").read_bytes())
        status, _, _ = self.nginx.http("GET", "/missing.html")
        self.assertEqual(status, 404)
        families, _ = MarionServer.metrics(self.nginx)  # parses as Prometheus text
        self.assertIn("marion_connections_total", families)

    async def test_upgrades_on_other_paths_are_refused_by_the_server_through_nginx(self):
        status, body = self.upgrade("/other", self.ORIGIN)
        self.assertEqual(status, 404, body)
        self.assertIn(b"/ws", body)  # the server's answer, relayed

    async def test_the_origin_is_checked_by_the_instances_through_nginx(self):
        for origin in ("https://elsewhere.example.test", None):
            with self.subTest(origin=origin):
                status, body = self.upgrade("/ws", origin)
                self.assertEqual(status, 403, body)
                self.assertIn(b"--allowed-origins", body)  # the server's answer, relayed
        client = await self.connect()  # with the allowed one, as every client here
        await client.hello()

    def upgrade(self, path, origin):
        """(status, body) of a WebSocket upgrade through nginx made by hand.
        (Not MarionServer.upgrade_status: it sends a second Host header,
        which the server ignores and nginx refuses with 400.)"""
        headers = {"Upgrade": "websocket", "Connection": "Upgrade",
                   "Sec-WebSocket-Version": "13", "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="}
        if origin is not None:
            headers["Origin"] = origin
        status, _, body = self.nginx.http("GET", path, headers=headers)
        return status, body

    async def test_operator_actions_and_large_bodies_are_refused_by_nginx(self):
        for path in ("/api/drain", "/api/reload"):
            with self.subTest(path=path):
                status, _, body = self.nginx.http(
                    "POST", path, headers={"Authorization": "Bearer x"}, body=b"")
                self.assertEqual(status, 403, body)
                self.assertIn(b"own port", body)
        status, _, body = self.nginx.http("POST", "/api/status", body=b"x" * (64 * 1024))
        self.assertEqual(status, 413, body[:200])
        for instance in self.instances:
            self.assertIs(instance.get_json("/api/status")["draining"], False)


class DrainFailover(NginxTestCase):
    SERVER_ENV = {"MARION_OPERATOR_TOKEN": "marion-nginx-drain-token"}

    async def test_new_clients_of_a_draining_instance_go_to_the_other(self):
        located = await self.connect_and_locate(2)
        draining, staying = self.instances
        status, _, body = draining.http(
            "POST", "/api/drain", body=b"",
            headers={"Authorization": f"Bearer {self.SERVER_ENV['MARION_OPERATOR_TOKEN']}"})
        self.assertTrue(200 <= status < 300, f"drain: {status} {body!r}")
        # Its own connections stay open (renders refused); new ones through
        # nginx get the 503 of its upgrade turned into the other instance.
        for client, instance in located:
            message, _ = await client.render(self.next_id())
            expected = ("error", "shutting_down") if instance == 0 else ("frame", None)
            self.assertEqual((message["type"], message.get("code")), expected, message)
        before = staying.get_json("/api/status")["connections"]
        for _ in range(3):
            await self.hello_and_frame(await self.connect())
        self.eventually(lambda: self.assertEqual(
            staying.get_json("/api/status")["connections"], before + 3))


class Failover(NginxTestCase):
    async def test_a_stopped_instance_closes_with_1001_and_new_clients_go_to_the_other(self):
        located = await self.connect_and_locate(4)
        stopping, staying = self.instances
        ours = [client for client, i in located if i == 0]
        theirs = [client for client, i in located if i == 1]
        self.assertTrue(ours and theirs, f"connections by instance: {[i for _, i in located]}")

        # A render queued when SIGTERM arrives is answered before the close.
        queued = self.next_id()
        read = stopping.render_requests()
        await ours[0].send_json({"type": "render", "id": queued, "width": 640, "height": 360})
        await asyncio.to_thread(stopping.wait_until_read, 1, read)
        stopping.signal(signal.SIGTERM)
        closes = await asyncio.gather(*(client.wait_closed(timeout=60) for client in ours))
        for n, (code, reason, messages) in enumerate(closes):
            with self.subTest(connection=n):
                self.assertEqual(code, 1001, f"closed through nginx with {code} {reason!r}")
        answers = [message for message, _ in closes[0][2]]
        self.assertEqual([m.get("id") for m in answers], [queued], answers)
        self.assertTrue(answers[0]["type"] in ("frame", "dropped")
                        or answers[0].get("code") == "shutting_down", answers[0])
        self.assertEqual(stopping.wait(), 0, stopping.output())

        # The other instance's connections go on.
        for client in theirs:
            await client.frame(self.next_id())
        # New clients are served by the other instance: the stopped one
        # refuses the connect, and nginx goes on to the next (least_conn
        # tries the stopped one first, since it has no connections).
        before = staying.get_json("/api/status")["connections"]
        fresh = 3
        for _ in range(fresh):
            await self.hello_and_frame(await self.connect())
        self.eventually(lambda: self.assertEqual(
            staying.get_json("/api/status")["connections"], before + fresh))
        log = self.nginx.error_log_text()
        self.assertIn(f"{stopping.host}:{stopping.port}", log,
                      "nginx did not try the stopped instance (so proxy_next_upstream was "
                      "not exercised)")
        self.assertIn("Connection refused", log)
        for path in ("/healthz", "/readyz"):
            for _ in range(3):
                status, _, body = self.nginx.http("GET", path)
                self.assertEqual(status, 200, f"{path} through nginx: {body!r}")


if __name__ == "__main__":
    marion_server.main()
