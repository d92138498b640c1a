#!/usr/bin/python3
"""nginx in front of several marion-server instances, with the shipped
deploy/nginx/marion.conf: WebSockets through the proxy get welcomes and
frames, least_conn spreads them over the instances, health and the web
client's files go through, operator actions and large bodies are refused;
when one instance stops (SIGTERM), its connections are closed with 1001
through the proxy while new clients are served by the other. With three
instances behind TLS (wss://, a self-signed certificate): the connections of
a guided tour (/ws?tour=ID) all reach one instance while different tours
spread, a presenter and ten viewers get its frames, and when the tour's
instance stops they reconnect, as the web client does (web-client/tour.js,
tests/browser/tours.test.mjs), to one other instance where the tour goes on.
The studio's requests (authoring, render jobs) all reach one instance, and a
preset over nginx's general body cap gets through to the server.

The shipped file is an http-level include (Debian's conf.d). The test writes
what Debian's nginx.conf would supply around it (events, http, logs and
temporary folders under a temporary prefix) and includes the shipped file
with only the `server` lines of its upstreams, the `listen` line and the
certificate paths replaced: the instances it started, a free loopback port
(with `ssl` or without) and a certificate made with openssl. Skipped when
/usr/sbin/nginx is absent.

    /usr/bin/python3 tests/server/test_nginx.py --server build/release/server/marion-server
"""
import asyncio
import ctypes
import hashlib
import http.client
import os
import pathlib
import re
import secrets
import signal
import socket
import ssl
import shutil
import subprocess
import sys
import tempfile
import time
import unittest

import websockets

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
UPSTREAM = re.compile(r"^upstream (\w+) \{\n(.*?)^\}", re.M | re.S)
CERTIFICATE_LINE = re.compile(r"^([ \t]*)(ssl_certificate(?:_key)?)[ \t]+[^;\n]+;", re.M)


def upstream_servers(text):
    """{upstream name: [its active `server` lines' addresses]} of a configuration."""
    return {m.group(1): [s.group(0).split()[1] for s in SERVER_LINE.finditer(m.group(2))]
            for m in UPSTREAM.finditer(text)}


def loopback_config(text, instances, port, certificate, key, tls=False):
    """The shipped configuration with the active `server` lines of each
    upstream replaced by one per instance (host, port), with the parameters
    of the block's first shipped line; its one `listen` line by
    127.0.0.1:port, with `ssl` when tls; and the paths of ssl_certificate and
    ssl_certificate_key by certificate and key."""
    blocks = list(UPSTREAM.finditer(text))
    if not blocks:
        raise AssertionError(f"{SHIPPED}: no `upstream NAME {{ ... }}` block")
    for block in reversed(blocks):  # from the end: earlier offsets stay valid
        body = block.group(2)
        servers = list(SERVER_LINE.finditer(body))
        if len(servers) < 2:
            raise AssertionError(f"{SHIPPED}: upstream {block.group(1)} has {len(servers)} "
                                 "server lines, not one per instance")
        indent, parameters = servers[0].group(1), servers[0].group(2)
        lines = "".join(f"{indent}server {host}:{p}{parameters};\n" for host, p in instances)
        first = servers[0].start()
        body = re.sub(SERVER_LINE, lambda m: lines if m.start() == first else "", body)
        text = text[:block.start(2)] + body + text[block.end(2):]
    listen = f"listen 127.0.0.1:{port}{' ssl' if tls else ''};"
    text, listens = re.subn(r"^([ \t]*)listen[ \t]+[^;\n]+;", rf"\g<1>{listen}", text, flags=re.M)
    if listens != 1:
        raise AssertionError(f"{SHIPPED}: {listens} active listen lines, expected one")
    paths = {"ssl_certificate": certificate, "ssl_certificate_key": key}
    text, certificates = CERTIFICATE_LINE.subn(
        lambda m: f"{m.group(1)}{m.group(2)} {paths[m.group(2)]};", text)
    if certificates != 2:
        raise AssertionError(f"{SHIPPED}: {certificates} ssl_certificate(_key) lines, expected 2")
    return text


def make_certificate(folder):
    """A self-signed certificate for 127.0.0.1 (EC P-256, valid one day):
    (certificate path, key path)."""
    certificate, key = folder / "marion.pem", folder / "marion.key"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt",
                    "ec_paramgen_curve:prime256v1", "-nodes", "-days", "1",
                    "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1",
                    "-keyout", str(key), "-out", str(certificate)],
                   check=True, capture_output=True, timeout=30)
    return certificate, key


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
    of the given MarionServers; with tls, clients use https:// and wss://
    and check its self-signed certificate. Its JSON and metrics helpers are
    MarionServer's."""

    get_json = MarionServer.get_json

    def __init__(self, instances, tls=False):
        self._tmp = tempfile.TemporaryDirectory(prefix="marion-nginx-test-")
        self.prefix = pathlib.Path(self._tmp.name)
        os.chmod(self.prefix, 0o755)
        self.instances = instances
        self.tls = tls
        self.host = "127.0.0.1"
        self.port = None
        self.process = None
        self.args = None
        self.error_log = self.prefix / "error.log"
        self.stderr_path = self.prefix / "stderr.log"
        self.certificate, self.key = make_certificate(self.prefix)
        self.ssl_context = ssl.create_default_context(cafile=str(self.certificate))

    @property
    def ws_url(self):
        return f"{'wss' if self.tls else 'ws'}://{self.host}:{self.port}/ws"

    def connect_args(self):
        """Client.connect's keyword arguments for this proxy."""
        return {"ssl": self.ssl_context} if self.tls else {}

    def http(self, method, path, headers=None, body=None, timeout=10):
        """(status, headers with lower-case names, body bytes) of one request
        through the proxy (MarionServer.http's, over TLS when tls)."""
        if self.tls:
            connection = http.client.HTTPSConnection(self.host, self.port, timeout=scaled(timeout),
                                                     context=self.ssl_context)
        else:
            connection = http.client.HTTPConnection(self.host, self.port, timeout=scaled(timeout))
        return marion_server.request(connection, method, path, headers, body)

    def command_for(self, site):
        """Writes `site` under nginx's main configuration: the command to run it."""
        (self.prefix / "marion.conf").write_text(site)
        (self.prefix / "nginx.conf").write_text(
            nginx_main_config(self.prefix, self.prefix / "marion.conf"))
        return [str(NGINX), "-p", str(self.prefix), "-c", str(self.prefix / "nginx.conf"),
                "-g", f"daemon off; pid {self.prefix}/nginx.pid; "
                      f"error_log {self.error_log} info;"]

    def configure(self, port):
        site = loopback_config(SHIPPED.read_text(),
                               [(i.host, i.port) for i in self.instances], port,
                               self.certificate, self.key, self.tls)
        return self.command_for(site)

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
    TLS = False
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
        for index in range(cls.INSTANCES):
            server = MarionServer(cls.instance_args(index), cls.SERVER_ENV)
            cls.addClassCleanup(server.stop)
            cls.instances.append(server.start())
        cls.nginx = Nginx(cls.instances, cls.TLS)
        cls.addClassCleanup(cls.nginx.cleanup)
        cls.nginx.start()

    @classmethod
    def instance_args(cls, index):
        """The command line of the index-th instance (SERVER_ARGS for all)."""
        return cls.SERVER_ARGS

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

    async def connect(self, query=""):
        """A WebSocket through nginx (to /ws and the query, e.g. "?tour=ID")."""
        client = await Client.connect(self.nginx.ws_url + query, origin=self.ORIGIN,
                                      **self.nginx.connect_args())
        self._clients.append(client)
        return client

    def upgrade(self, path, origin):
        """(status, body) of a WebSocket upgrade through nginx made by hand.
        (http.client's own Host header: the proxy's address.)"""
        headers = {"Upgrade": "websocket", "Connection": "Upgrade",
                   "Sec-WebSocket-Version": "13", "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="}
        if origin is not None:
            headers["Origin"] = origin
        status, _, body = self.nginx.http("GET", path, headers=headers)
        return status, body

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
        self.assertEqual(servers, [f"{i.host}:{i.port}" for i in self.instances] * 2)
        # Both upstreams: the same instances, in the same order.
        self.assertEqual(upstream_servers(used), {
            name: [f"{i.host}:{i.port}" for i in self.instances]
            for name in ("marion", "marion_by_key")})
        # Nothing else changed: the lines outside the upstreams, listen and
        # the certificate paths are the shipped ones.
        def rest(text):
            return [line for line in text.splitlines()
                    if not re.match(r"\s*(server\s+\S+:\d+|listen|ssl_certificate(_key)?)\s",
                                    line)]
        self.assertEqual(rest(used), rest(shipped))

    def test_the_shipped_upstreams_list_the_same_instances_and_tls_is_on(self):
        # An operator who edits one upstream and not the other sends tours
        # and other connections to different sets of instances.
        shipped = SHIPPED.read_text()
        servers = upstream_servers(shipped)
        self.assertEqual(set(servers), {"marion", "marion_by_key"})
        self.assertEqual(servers["marion"], servers["marion_by_key"])
        self.assertGreaterEqual(len(servers["marion"]), 2)
        self.assertRegex(shipped, r"(?m)^upstream marion \{\n(?:.*\n)*?\s*least_conn;")
        self.assertRegex(shipped,
                         r"(?m)^upstream marion_by_key \{\n(?:.*\n)*?\s*hash \$marion_key consistent;")
        self.assertRegex(shipped, r"(?m)^\s*listen\s+443\s+ssl;")
        self.assertRegex(shipped, r"(?m)^\s*ssl_protocols\s+TLSv1\.2 TLSv1\.3;")

    def test_the_shipped_file_as_is_passes_nginx_t(self):
        # The operator's variant: the shipped instances and port, unchanged,
        # with the certificate paths edited (nginx -t parses and checks it,
        # loading the certificate; it does not need port 443 free).
        prefix = self.nginx.prefix / "as-shipped"
        prefix.mkdir(exist_ok=True)
        paths = {"ssl_certificate": self.nginx.certificate, "ssl_certificate_key": self.nginx.key}
        site, count = CERTIFICATE_LINE.subn(
            lambda m: f"{m.group(1)}{m.group(2)} {paths[m.group(2)]};", SHIPPED.read_text())
        self.assertEqual(count, 2)
        (prefix / "marion.conf").write_text(site)
        (prefix / "nginx.conf").write_text(nginx_main_config(prefix, prefix / "marion.conf"))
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
        for origin in ("https://elsewhere.example.test", f"http://127.0.0.1:{self.nginx.port}"):
            with self.subTest(origin=origin):
                status, body = self.upgrade("/ws", origin)
                self.assertEqual(status, 403, body)
                self.assertIn(b"--allowed-origins", body)  # the server's answer, relayed
        client = await self.connect()  # with the allowed one, as every client here
        await client.hello()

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
    async def test_a_page_on_the_proxy_connects_and_a_page_elsewhere_is_refused(self):
        # The instances' default: their own origin, which nginx's
        # X-Forwarded-Proto and -Port say is the proxy's.
        page = f"http://{self.nginx.host}:{self.nginx.port}"
        client = await Client.connect(self.nginx.ws_url, origin=page)
        self._clients.append(client)
        await self.hello_and_frame(client)
        status, body = self.upgrade("/ws", "http://elsewhere.example.test")
        self.assertEqual(status, 403, body)
        self.assertIn(f'own origin is "{page}"'.encode(), body)
        status, _, body = self.nginx.http("GET", "/api/origin?origin=" + page.replace(":", "%3A"))
        self.assertIn(b'"allowed":true', body)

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



# How the web client comes back to a tour (web-client/connection.js, tour.js),
# mirrored here to drive ten viewers cheaply; tests/browser/tours.test.mjs runs
# the web client's own code through the same steps.
RECONNECT_DELAY_S = 0.5        # connection.js: MIN_BACKOFF_MS, the first reconnection
REJOIN_BACKOFF_S = (0.25, 5.0)  # tour.js: unknown_tour retried from 250 ms, doubling to 5 s
REJOIN_FOR_S = 60.0            # tour.js: REJOIN_FOR_MS, then the tour counts as ended


async def next_tour_message(client, timeout=30):
    """The next `tour` or `error` message, past frames and viewer counts."""
    while True:
        message, _ = await client.recv_message(timeout)
        if message["type"] == "error" or (message["type"] == "tour"
                                          and message["action"] != "viewers"):
            return message


# A tour's key by its id: the id is the first 16 hex digits of the key's
# SHA-256, and only the key presents it (docs/protocol.md, "Guided tours").
TOUR_KEYS = {}


def new_tour_id():
    key = secrets.token_hex(16)
    tour_id = hashlib.sha256(key.encode()).hexdigest()[:16]
    TOUR_KEYS[tour_id] = key
    return tour_id


async def next_frame(client, timeout=30):
    """The next frame (message, jpeg), past tour messages."""
    while True:
        message, jpeg = await client.recv_message(timeout)
        if message["type"] == "frame":
            return message, jpeg


class ToursAcrossReplicas(NginxTestCase):
    """Three instances behind TLS: every connection of a tour reaches one
    instance, and the tour survives that instance's stop."""

    INSTANCES = 3
    TLS = True

    async def tour_client(self, tour_id):
        client = await self.connect(f"?tour={tour_id}")
        await client.hello()
        return client

    async def present(self, tour_id):
        presenter = await self.tour_client(tour_id)
        await presenter.send_json({"type": "tour", "action": "start", "key": TOUR_KEYS[tour_id]})
        started = await next_tour_message(presenter)
        self.assertEqual((started.get("action"), started.get("tour")), ("started", tour_id),
                         started)
        return presenter

    async def join(self, viewer, tour_id, patient=False):
        """Joins; with patient, retries unknown_tour as the web client does
        after a reconnection. The number of unknown_tour answers."""
        refused = 0
        delay = REJOIN_BACKOFF_S[0]
        deadline = time.monotonic() + REJOIN_FOR_S
        while True:
            await viewer.send_json({"type": "tour", "action": "join", "tour": tour_id})
            answer = await next_tour_message(viewer)
            if answer.get("action") == "joined":
                self.assertEqual(answer["tour"], tour_id)
                return refused
            self.assertEqual(answer.get("code"), "unknown_tour", answer)
            refused += 1
            if not patient or time.monotonic() > deadline:
                self.fail(f"tour {tour_id}: {answer}")
            await asyncio.sleep(delay)
            delay = min(delay * 2, REJOIN_BACKOFF_S[1])

    def tours(self):
        """{instance index: (tours, viewers)} of the running instances."""
        return {n: (s["tours"]["tours"], s["tours"]["viewers"])
                for n, s in ((n, i.get_json("/api/status")) for n, i in enumerate(self.instances)
                             if i.process.poll() is None)}

    def wait_for_no_tours(self):
        """Until no running instance has a tour (each test starts with none)."""
        self.instances[0].wait_until(
            lambda: all(count == 0 for count, _ in self.tours().values()), 10,
            "the tours to end")

    async def test_secure_websockets_and_https_through_tls(self):
        client = await self.connect()
        self.assertTrue(self.nginx.ws_url.startswith("wss://"))
        await self.hello_and_frame(client)
        # A page on the proxy's https:// origin is the instances' own.
        page = await Client.connect(self.nginx.ws_url, origin=f"https://{self.nginx.host}:"
                                    f"{self.nginx.port}", **self.nginx.connect_args())
        self._clients.append(page)
        await page.hello()
        status, _, body = self.nginx.http("GET", "/healthz")
        self.assertEqual((status, body.strip()), (200, b"ok"))
        # The certificate is checked: without its CA the handshake fails.
        with self.assertRaises(ssl.SSLCertVerificationError):
            await websockets.connect(self.nginx.ws_url, open_timeout=scaled(20))
        # Plain HTTP to the TLS port is refused by nginx.
        plain = http.client.HTTPConnection(self.nginx.host, self.nginx.port, timeout=scaled(10))
        try:
            plain.request("GET", "/healthz")
            self.assertEqual(plain.getresponse().status, 400)
        finally:
            plain.close()

    async def test_spread_tours_over_instances_with_each_tour_on_one(self):
        ids = [new_tour_id() for _ in range(24)]
        presenters = [await self.present(i) for i in ids]
        # Each viewer reaches its presenter's instance: joined, never unknown_tour.
        viewers = []
        for tour_id in ids:
            viewer = await self.tour_client(tour_id)
            self.assertEqual(await self.join(viewer, tour_id), 0)
            viewers.append(viewer)
        tours = self.tours()
        verbose(f"(tours, viewers) per instance: {tours}")
        self.assertEqual(sum(n for n, _ in tours.values()), len(ids))
        self.assertEqual([n for n, _ in tours.values()], [v for _, v in tours.values()])
        # 24 ids over 3 instances: all on one would mean the hash is not used.
        self.assertGreaterEqual(sum(1 for n, _ in tours.values() if n > 0), 2, tours)
        # leave ends each tour at once (a presenter that only disconnects
        # leaves its tour waiting --tour-grace seconds for it).
        for presenter in presenters:
            await presenter.send_json({"type": "tour", "action": "leave"})
        for client in presenters + viewers:
            await client.close()
        self.wait_for_no_tours()

    async def test_stopping_a_tours_instance_moves_the_whole_tour_to_another(self):
        tour_id = new_tour_id()
        presenter = await self.present(tour_id)
        viewers = [await self.tour_client(tour_id) for _ in range(10)]
        for viewer in viewers:
            self.assertEqual(await self.join(viewer, tour_id), 0)
        tours = self.tours()
        hosting = [n for n, (count, _) in tours.items() if count]
        self.assertEqual(len(hosting), 1, tours)
        self.assertEqual(tours[hosting[0]], (1, 10))

        async def frames_reach_every_viewer(count):
            sent = []
            for _ in range(count):
                id = self.next_id()
                await presenter.send_json({"type": "render", "id": id, "width": 160,
                                           "height": 90})
                message, jpeg = await next_frame(presenter)  # past the viewer counts
                self.assertEqual(message["id"], id)
                sent.append((id, jpeg))
            for n, viewer in enumerate(viewers):
                for id, jpeg in sent:
                    message, got = await next_frame(viewer)
                    self.assertEqual((message["id"], message["tour"], got), (id, tour_id, jpeg),
                                     f"viewer {n}")

        await frames_reach_every_viewer(3)

        # The tour's instance stops: all eleven are closed with 1001.
        stopping = self.instances[hosting[0]]
        stopping.signal(signal.SIGTERM)
        closes = await asyncio.gather(*(c.wait_closed(timeout=60) for c in [presenter] + viewers))
        self.assertEqual([code for code, _, _ in closes], [1001] * 11, closes)
        self.assertEqual(stopping.wait(), 0, stopping.output())

        # They come back through nginx as the web client does: the viewers
        # first (retrying unknown_tour), the presenter a second later, which
        # starts the tour again under its id.
        await asyncio.sleep(RECONNECT_DELAY_S)

        async def rejoin():
            viewer = await self.tour_client(tour_id)
            return viewer, await self.join(viewer, tour_id, patient=True)

        rejoining = [asyncio.create_task(rejoin()) for _ in viewers]
        await asyncio.sleep(1.0)
        # Where the tour is not running, one who knows only its id cannot
        # present it.
        intruder = await self.tour_client(tour_id)
        await intruder.send_json({"type": "tour", "action": "start"})
        self.assertEqual((await next_tour_message(intruder)).get("code"), "bad_key")
        await intruder.close()
        presenter = await self.present(tour_id)
        results = await asyncio.gather(*rejoining)
        viewers = [viewer for viewer, _ in results]
        refused = [n for _, n in results]
        verbose(f"unknown_tour answers before the presenter was back: {refused}")
        self.assertTrue(any(refused), "no viewer came back before the presenter")

        # One other instance holds the whole tour, and its frames flow again.
        tours = self.tours()
        self.assertEqual(sorted(tours.values()), [(0, 0), (1, 10)], tours)
        await frames_reach_every_viewer(2)
        log = self.nginx.error_log_text()
        self.assertIn(f"{stopping.host}:{stopping.port}", log,
                      "nginx did not try the stopped instance (the hash did not pick it)")


STUDIO_TOKEN = "nginx-studio-test-token"
STUDIO_VIEWS = [marion_server.OVERVIEW_VIEW, marion_server.NUCLEUS_VIEW]
# 0.5 s at 10 frames/s: 6 frames.
STUDIO_STORY = {"name": "tiny", "steps": [{"preset": "overview", "hold": 0.1},
                                          {"preset": "nucleus", "transition": 0.4}]}


class StudioOnOneInstance(NginxTestCase):
    """The studio through the shipped proxy: every authoring and render-job
    request reaches the same instance. Each instance has a presets folder of
    its own here (where an operator would give them one shared folder), so a
    request that reached another instance would not find what the first one
    saved, nor its job."""

    SERVER_ENV = {"MARION_AUTHOR_TOKEN": STUDIO_TOKEN}

    @classmethod
    def setUpClass(cls):
        cls._folders = [tempfile.TemporaryDirectory(prefix=f"marion-nginx-presets-{i}-")
                        for i in range(cls.INSTANCES)]
        for folder in cls._folders:
            cls.addClassCleanup(folder.cleanup)
        super().setUpClass()

    @classmethod
    def instance_args(cls, index):
        return ("--presets", cls._folders[index].name, "--watch-presets", "0")

    def call(self, method, path, body=None):
        return marion_server.authored(self.nginx.http, method, path, STUDIO_TOKEN, body)

    def holders(self, file_name):
        return [i for i, folder in enumerate(self._folders)
                if os.path.exists(os.path.join(folder.name, file_name))]

    async def test_edits_and_render_jobs_meet_on_one_instance(self):
        for view in STUDIO_VIEWS:
            status, _, answer = self.call("PUT", f"/api/views/{view['name']}", view)
            self.assertEqual(status, 201, answer)
        status, headers, _ = self.call("PUT", "/api/stories/tiny", STUDIO_STORY)
        self.assertEqual(status, 201)
        # Saved by one instance, and every later request finds it there with
        # the same version (least_conn alone would alternate between the two).
        holder = self.holders("tiny.story.json")
        self.assertEqual(len(holder), 1, holder)
        self.assertEqual(self.holders("overview.view.json"), holder)
        etags = {self.call("GET", "/api/stories/tiny")[1].get("etag") for _ in range(6)}
        self.assertEqual(etags, {headers["etag"]})
        listed = {self.call("GET", "/api/views")[0] for _ in range(4)}
        self.assertEqual(listed, {200})

        if shutil.which("ffmpeg") is None:
            verbose("ffmpeg is absent: the render job through nginx is not tried")
            return
        status, _, job = self.call("POST", "/api/render-jobs",
                                   {"story": "tiny", "width": 96, "height": 64, "fps": 10})
        self.assertEqual(status, 202, job)
        deadline = time.monotonic() + scaled(120)
        while True:
            status, _, state = self.call("GET", f"/api/render-jobs/{job['id']}")
            self.assertEqual(status, 200, state)
            if state["state"] in ("done", "failed"):
                break
            self.assertLess(time.monotonic(), deadline, state)
            await asyncio.sleep(0.1)
        self.assertEqual(state["state"], "done", state)
        status, headers, video = self.call("GET", f"/api/render-jobs/{job['id']}/video")
        self.assertEqual((status, headers.get("content-type")), (200, "video/mp4"))
        self.assertEqual(len(video), state["video_bytes"])
        self.assertEqual(video[4:8], b"ftyp")

    async def test_a_large_preset_reaches_the_server(self):
        # Over nginx's 16k for other requests, within the server's 64 KiB: the
        # server's own answer (a schema error for the padding), not nginx's 413.
        padded = dict(STUDIO_VIEWS[0], padding="x" * 40_000)
        status, headers, answer = self.call("PUT", "/api/views/padded", padded)
        self.assertEqual(status, 400, answer)
        self.assertIn("json", headers.get("content-type", ""))
        self.assertEqual(answer["error"], "bad_body", answer)
        # Over the server's cap: its refusal, in its words.
        status, _, answer = self.call("PUT", "/api/views/padded",
                                      dict(STUDIO_VIEWS[0], padding="x" * 70_000))
        self.assertEqual(status, 413)
        self.assertIn(b"body limit", answer)


class RouteKeyNginx(Nginx):
    """nginx with only the ingress controller's tour-routing snippet and a
    server that answers every request with $marion_route."""

    def configure(self, port):
        import yaml  # python3-yaml, which yamllint (deploy/install-deps.sh) brings
        routing = yaml.safe_load((ROOT / "deploy/k8s/ingress-nginx-tour-routing.yaml").read_text())
        ingress = yaml.safe_load((ROOT / "deploy/k8s/ingress.yaml").read_text())
        key = ingress["metadata"]["annotations"]["nginx.ingress.kubernetes.io/upstream-hash-by"]
        site = (routing["data"]["http-snippet"] +
                f"server {{\n    listen 127.0.0.1:{port};\n"
                f"    location / {{\n        default_type text/plain;\n"
                f"        return 200 \"{key}\";\n    }}\n}}\n")
        return self.command_for(site)


class IngressRouteKey(unittest.TestCase):
    """The key ingress.yaml's upstream-hash-by names, made by the snippet of
    deploy/k8s/ingress-nginx-tour-routing.yaml, in a real nginx: a tour's
    id for /ws?tour=ID, one shared key for the studio's requests, a key of
    each request's own otherwise (an empty or shared one would send every
    such request to one pod)."""

    def test_a_tour_is_its_key_and_any_other_request_has_a_key_of_its_own(self):
        if not NGINX.exists():
            self.skipTest(f"{NGINX} is absent")
        nginx = RouteKeyNginx([])
        self.addCleanup(nginx.cleanup)
        nginx.start()
        def key(path):
            status, _, body = nginx.http("GET", path)
            self.assertEqual(status, 200, nginx.output())
            return body.decode()
        tour = secrets.token_hex(8)
        self.assertEqual([key(f"/ws?tour={tour}") for _ in range(3)], [tour] * 3)
        others = [key(path) for path in ("/ws", "/ws", "/ws?tour=", "/", "/api/status")]
        for other in others:
            self.assertRegex(other, "^[0-9a-f]{32}$")  # $request_id
        self.assertEqual(len(set(others)), len(others), others)
        studio = ("/api/views", "/api/views/overview", "/api/stories/a?x=1",
                  f"/api/render-jobs/{tour}/video", "/api/render-jobs")
        self.assertEqual([key(path) for path in studio], ["studio"] * len(studio))
        self.assertRegex(key("/api/viewsx"), "^[0-9a-f]{32}$")


if __name__ == "__main__":
    marion_server.main()
