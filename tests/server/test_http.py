#!/usr/bin/python3
"""marion-server's HTTP side (docs/protocol.md, "HTTP endpoints"): health and
readiness, /metrics in the Prometheus text format, the JSON APIs, the static
files and what must never be served, upgrades on other paths, the WebSocket
origin check (the server's own origin by default, behind proxies too; `*`)
and /api/origin, and operator actions: disabled without a token, and with
one from --operator-token-file, which is never logged or shown.

    /usr/bin/python3 tests/server/test_http.py --server build/release/server/marion-server
"""
import os
import pathlib
import socket
import subprocess
import tempfile
import unittest
import urllib.parse

import marion_server
from marion_server import (VALIDATORS, Client, ServerTestCase, connection_refusal,
                           parse_prometheus, scaled)

FORBIDDEN_STATUSES = (400, 403, 404)
SECRET = b"secret-marker-d00d"
PASSWD = b"root:"


class Http(ServerTestCase):
    # The default: no operator token in the environment (the harness removes it).
    SERVER_ARGS = ()

    async def test_healthz_and_readyz(self):
        status, _, body = self.server.http("GET", "/healthz")
        self.assertEqual((status, body.strip()), (200, b"ok"))
        status, _, _ = self.server.http("GET", "/readyz")
        self.assertEqual(status, 200)

    async def test_unknown_path_is_404(self):
        status, _, _ = self.server.http("GET", "/api/nothing-here")
        self.assertEqual(status, 404)

    async def test_api_schema_equals_the_welcome_schema(self):
        client = await self.connect()
        welcome = await client.hello()
        self.assertEqual(self.server.get_json("/api/schema"), welcome["schema"])

    async def test_api_status_has_the_documented_keys(self):
        client = await self.connect()
        welcome = await client.hello()
        self.server.wait_until(lambda: self.server.get_json("/api/status")["workers"][0]["load"]
                               == 0, 10, "no load")
        before = self.server.get_json("/api/status")
        await client.frame(self.next_id())
        status = self.eventually(lambda: self.checked_status(before))
        self.assertLessEqual({"protocol", "dataset", "scene", "draining", "ready", "connections",
                              "workers", "devices", "last_error", "shader_error"}, set(status))
        self.assertRegex(status["scene"]["version"], "^[0-9a-f]{16}$")
        self.assertIsNone(status["shader_error"])
        self.assertEqual(status["protocol"], 1)
        self.assertEqual({k: status["dataset"][k] for k in ("name", "version")},
                         welcome["dataset"])
        # No data update was refused, and nothing is watched without --watch-data.
        self.assertEqual((status["dataset"]["error"], status["dataset"]["watch"]), (None, None))
        self.assertIs(status["draining"], False)
        self.assertIs(status["ready"], True)
        self.assertIsInstance(status["connections"], int)
        self.assertGreaterEqual(status["connections"], 1)
        self.assertIsInstance(status["devices"], list)
        self.assertGreaterEqual(len(status["devices"]), 1)
        self.assertEqual(len(status["workers"]), 1)  # --workers 1
        worker = status["workers"][0]
        self.assertLessEqual({"worker", "device", "ready", "load", "frames", "errors"}, set(worker))
        self.assertEqual(worker["worker"], 0)
        self.assertIs(worker["ready"], True)
        # The EGL vendor the worker's context found ("Mesa Project" on
        # llvmpipe), on its device only: listing the devices opens none.
        self.assertIsInstance(worker["egl_vendor"], str)
        self.assertNotEqual(worker["egl_vendor"], "")
        self.assertIsInstance(worker["driver"], str)
        vendors = {d["index"]: d["egl_vendor"] for d in status["devices"]}
        self.assertEqual(vendors.pop(worker["device_index"]), worker["egl_vendor"])
        self.assertEqual(set(vendors.values()) - {None}, set(), "devices no worker opened")

    def checked_status(self, before):
        status = self.server.get_json("/api/status")
        self.assertEqual(status["workers"][0]["frames"], before["workers"][0]["frames"] + 1)
        return status

    async def test_api_costs_has_the_documented_keys(self):
        costs = self.server.get_json("/api/costs")
        self.assertEqual(costs["policy"], "least-queue")
        self.assertEqual(len(costs["workers"]), 1)
        self.assertLessEqual({"id", "device", "queued", "load"}, set(costs["workers"][0]))
        self.assertIsInstance(costs["workers"][0]["device"], str)

    async def test_metrics_parse_and_count_frames(self):
        self.server.wait_idle()
        families, headers = self.server.metrics()
        self.assertTrue(headers.get("content-type", "").startswith("text/plain"),
                        headers.get("content-type"))
        expected = {
            "marion_frames_total": ("counter", {"worker"}),
            "marion_errors_total": ("counter", {"code"}),
            "marion_render_requests_total": ("counter", set()),
            "marion_dropped_total": ("counter", set()),
            "marion_render_seconds": ("histogram", set()),
            "marion_encode_seconds": ("histogram", set()),
            "marion_queue_seconds": ("histogram", set()),
            "marion_frame_bytes_total": ("counter", set()),
            "marion_frame_host_copies_total": ("counter", set()),
            "marion_worker_load": ("gauge", {"worker"}),
            "marion_connections": ("gauge", set()),
            "marion_connections_total": ("counter", set()),
        }
        for name, (kind, labels) in expected.items():
            with self.subTest(metric=name):
                self.assertIn(name, families, f"/metrics has no {name}")
                self.assertEqual(families[name].type, kind, name)
                for sample, sample_labels, _ in families[name].samples:
                    self.assertEqual(set(sample_labels) - {"le"}, labels, sample)

        client = await self.connect()
        message, _, _ = await client.frame(self.next_id())
        await client.send("not json")
        error, _ = await client.recv_message()
        self.assertEqual(error["code"], "bad_json")
        worker = str(message["worker"])

        def check():
            after, _ = self.server.metrics()

            def grew(name, sample=None, **labels):
                self.assertIn(name, after, f"/metrics has no {name}")
                sample = sample or name
                old = sum(v for n, l, v in families[name].samples if n == sample and l == labels)
                return after[name].value(sample, **labels) - old

            self.assertEqual(grew("marion_frames_total", worker=worker), 1)
            self.assertEqual(grew("marion_frame_bytes_total"), message["bytes"])
            self.assertEqual(grew("marion_errors_total", code="bad_json"), 1)
            self.assertEqual(grew("marion_connections_total"), 1)
            for histogram in ("marion_render_seconds", "marion_encode_seconds",
                              "marion_queue_seconds"):
                self.assertEqual(grew(histogram, histogram + "_count"), 1, histogram)
            self.assertEqual(after["marion_frame_host_copies_total"].total(), 0)
            self.assertEqual(after["marion_connections"].total(), 1)
            self.assertEqual(after["marion_worker_load"].value(worker=worker), 0)

        self.eventually(check)

    async def test_metrics_name_only_documented_error_codes(self):
        families, _ = self.server.metrics()
        codes = {labels["code"] for _, labels, _ in families["marion_errors_total"].samples}
        documented = set(VALIDATORS["error"].schema["properties"]["code"]["enum"])
        self.assertLessEqual(codes, documented, "marion_errors_total counts codes that "
                             "docs/protocol.md does not list (so a client may receive them)")

    async def test_metrics_count_dropped_renders(self):
        self.server.wait_idle()
        families, _ = self.server.metrics()
        client = await self.connect()
        ids = [self.next_id() for _ in range(5)]
        for id in ids:
            await client.send_json({"type": "render", "id": id, "width": 640, "height": 360})
        dropped = 0
        for _ in ids:
            message, _ = await client.recv_message(timeout=60)
            dropped += message["type"] == "dropped"
        self.assertGreaterEqual(dropped, 1)

        def check():
            after, _ = self.server.metrics()
            self.assertEqual(after["marion_dropped_total"].value()
                             - families["marion_dropped_total"].value(), dropped)
            self.assertEqual(after["marion_render_requests_total"].value()
                             - families["marion_render_requests_total"].value(), len(ids))

        self.eventually(check)

    # --- static files --------------------------------------------------------

    async def test_root_serves_index_html(self):
        status, headers, body = self.server.http("GET", "/")
        self.assertEqual(status, 200)
        self.assertTrue(headers.get("content-type", "").startswith("text/html"), headers)
        self.assertEqual(body, (self.server.web_root / "index.html").read_bytes())
        status, _, same = self.server.http("GET", "/index.html")
        self.assertEqual((status, same), (200, body))

    async def test_files_have_their_mime_types(self):
        for path, types in (("/app.js", ("text/javascript", "application/javascript")),
                            ("/style.css", ("text/css",))):
            with self.subTest(path=path):
                status, headers, body = self.server.http("GET", path)
                self.assertEqual(status, 200)
                self.assertIn(headers.get("content-type", "").split(";")[0].strip(), types)
                self.assertEqual(body, (self.server.web_root / path[1:]).read_bytes())

    async def test_a_missing_file_is_404(self):
        status, _, _ = self.server.http("GET", "/missing.html")
        self.assertEqual(status, 404)

    async def test_nothing_outside_the_root_is_served(self):
        paths = ["/../secret.txt", "/..%2fsecret.txt", "/%2e%2e/secret.txt", "/%2E%2E%2Fsecret.txt",
                 "/sub/../../secret.txt", "/sub/%2e%2e/%2e%2e/secret.txt", "/..\\secret.txt",
                 "/../../../../../../etc/passwd", "/%2e%2e/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
                 "//etc/passwd", "/%2fetc%2fpasswd", "/etc/passwd%00.html", "/.%2e/secret.txt",
                 "/link.txt"]
        for path in paths:
            with self.subTest(path=path):
                status, _, body = self.server.http("GET", path)
                self.assertIn(status, FORBIDDEN_STATUSES, f"{path}: {status} {body[:80]!r}")
                self.assertNotIn(SECRET, body)
                self.assertNotIn(PASSWD, body)

    async def test_a_directory_is_not_listed(self):
        for path in ("/sub", "/sub/"):
            with self.subTest(path=path):
                status, _, body = self.server.http("GET", path)
                self.assertNotEqual(status, 200, f"{path}: {body[:200]!r}")
                self.assertNotIn(b"inner.txt", body)
        status, _, body = self.server.http("GET", "/sub/inner.txt")
        self.assertEqual((status, body), (200, b"inner-marker-77aa\n"))

    async def test_upgrade_on_another_path_is_404(self):
        base = f"ws://{self.server.host}:{self.server.port}"
        for path in ("/", "/wss", "/ws/extra", "/api/status"):
            with self.subTest(path=path):
                self.assertEqual(await connection_refusal(base + path), 404)
        self.assertIsNone(await connection_refusal(self.server.ws_url))

    # --- WebSocket origins: the default is the server's own --------------------

    def own_origin(self):
        return f"http://{self.server.host}:{self.server.port}"

    async def test_the_own_origin_and_clients_without_one_open_a_websocket(self):
        own = self.own_origin()
        for origin in (own, own.replace("http://", "HTTP://"), None):
            with self.subTest(origin=origin):
                status, body = self.server.upgrade_status(origin=origin)
                self.assertEqual(status, 101, body)
        client = await self.connect(origin=own)  # a browser on the page this server serves
        await client.frame(self.next_id())
        self.assertIsNone(await connection_refusal(self.server.ws_url))  # no Origin

    async def test_another_origin_is_refused_with_403_saying_why(self):
        for origin in ("http://evil.example", f"http://{self.server.host}:{self.server.port + 1}",
                       f"https://{self.server.host}:{self.server.port}", "null"):
            with self.subTest(origin=origin):
                status, body = self.server.upgrade_status(origin=origin)
                self.assertEqual(status, 403, body)
                self.assertIn(f'"{origin}"'.encode(), body)
                self.assertIn(f'own origin is "{self.own_origin()}" (from Host)'.encode(), body)
                self.assertIn(b"--allowed-origins", body)
                self.assertEqual(await connection_refusal(self.server.ws_url, origin=origin), 403)

    async def test_behind_a_proxy_the_own_origin_is_the_one_the_browser_used(self):
        accepted = [
            # nginx: Host $host, X-Forwarded-Proto $scheme (TLS on 443).
            ("https://cells.example.org", {"Host": "cells.example.org",
                                           "X-Forwarded-Proto": "https"}),
            # ...with X-Forwarded-Host $http_host on another port.
            ("https://cells.example.org:8443", {"Host": "127.0.0.1",
                                                "X-Forwarded-Host": "cells.example.org:8443",
                                                "X-Forwarded-Proto": "https"}),
            # An ingress: X-Forwarded-Port, the Host in another case.
            ("https://cells.example.org", {"Host": "marion-server",
                                           "X-Forwarded-Host": "Cells.Example.org",
                                           "X-Forwarded-Proto": "https",
                                           "X-Forwarded-Port": "443"}),
            ("http://[::1]:8080", {"Host": "[::1]:8080"}),
        ]
        for origin, headers in accepted:
            with self.subTest(origin=origin, headers=headers):
                status, body = self.server.upgrade_status(origin=origin, headers=headers)
                self.assertEqual(status, 101, body)
        refused = [
            # A TLS proxy that does not say so: the reason shows what the server saw.
            ("https://cells.example.org", {"Host": "cells.example.org"},
             b'own origin is "http://cells.example.org" (from Host)'),
            # nginx's $host drops the port: without X-Forwarded-Host or -Port it is lost.
            ("https://cells.example.org:8443", {"Host": "cells.example.org",
                                                "X-Forwarded-Proto": "https"},
             b'own origin is "https://cells.example.org" (from Host and X-Forwarded-Proto)'),
            ("https://evil.example", {"Host": "cells.example.org", "X-Forwarded-Proto": "https"},
             b'own origin is "https://cells.example.org"'),
        ]
        for origin, headers, reason in refused:
            with self.subTest(origin=origin, headers=headers):
                status, body = self.server.upgrade_status(origin=origin, headers=headers)
                self.assertEqual(status, 403, body)
                self.assertIn(reason, body)

    async def test_api_origin_says_why_a_page_is_refused_to_any_page(self):
        evil = "http://evil.example"
        status, body = self.server.upgrade_status(origin=evil)
        self.assertEqual(status, 403)
        query = "/api/origin?origin=" + urllib.parse.quote(evil, safe="")
        status, headers, _ = self.server.http("GET", query)
        self.assertEqual(headers.get("access-control-allow-origin"), "*")  # readable cross-origin
        self.assertEqual(self.server.get_json(query), {
            "origin": evil, "allowed": False, "reason": body.decode().strip(),
            "own_origin": self.own_origin(), "policy": "self"})
        # The Origin header when there is no parameter (a cross-origin fetch).
        status, _, answer = self.server.http("GET", "/api/origin", headers={"Origin": evil})
        self.assertIn(b'"allowed":false', answer)
        own = self.server.get_json("/api/origin?origin=" + urllib.parse.quote(self.own_origin()))
        self.assertEqual((own["allowed"], own["reason"]), (True, None))
        self.assertEqual(self.server.get_json("/api/origin")["origin"], None)
        status, _, _ = self.server.http("GET", "/api/origin?origin=%zz")
        self.assertEqual(status, 400)

    # --- operator actions without a token --------------------------------------

    async def test_a_body_refused_unread_still_gets_its_answer(self):
        # The answer (413) comes as soon as the header says too much; the
        # client, a proxy say, is still sending the body. The server reads
        # and drops the rest before it closes: closing with it unread would
        # reset the connection under the answer (nginx then says 502).
        sock = socket.create_connection((self.server.host, self.server.port), timeout=10)
        body = b"x" * (600 * 1024)  # over the 64 KiB a body may have, within the 1 MiB dropped
        sock.sendall(b"PUT /api/views/big HTTP/1.1\r\nHost: x\r\nContent-Type: "
                     b"application/json\r\nContent-Length: %d\r\n\r\n" % len(body))
        sent = 0
        try:
            while sent < len(body):
                sent += sock.send(body[sent:sent + 65536])
        except (BrokenPipeError, ConnectionResetError) as error:
            self.fail(f"the server reset the connection after {sent} bytes of the body: {error}")
        answer = b""
        while True:
            chunk = sock.recv(65536)
            if not chunk:
                break
            answer += chunk
        sock.close()
        self.assertTrue(answer.startswith(b"HTTP/1.1 413"), answer[:200])

    async def test_operator_actions_are_disabled_without_a_token(self):
        for path in ("/api/drain", "/api/reload"):
            for headers in ({}, {"Authorization": "Bearer anything"}):
                with self.subTest(path=path, headers=headers):
                    status, _, body = self.server.http("POST", path, headers=headers, body=b"")
                    self.assertEqual(status, 403, body)
                    self.assertIn(b"operator actions are disabled", body)
        status, _, _ = self.server.http("GET", "/readyz")
        self.assertEqual(status, 200, "a refused drain drained the server")
        client = await self.connect()
        await client.frame(self.next_id())


TOKEN = "marion-file-token-" + os.urandom(8).hex()


class OpenOriginsAndTokenFile(ServerTestCase):
    """One server for two settings: `--allowed-origins *`, and the token from
    --operator-token-file, its newline dropped, which neither the log at its
    most verbose nor any answer shows. (unittest runs the tests in name
    order: the origins' before the drain.)"""
    SERVER_ARGS = ()

    @classmethod
    def setUpClass(cls):
        cls.folder = tempfile.TemporaryDirectory(prefix="marion-token-test-")
        path = pathlib.Path(cls.folder.name) / "token"
        path.write_text(TOKEN + "\n")  # as `echo TOKEN > file` writes it
        cls.SERVER_ARGS = ("--allowed-origins", "*", "--operator-token-file", str(path),
                           "--log-level", "trace")
        super().setUpClass()

    @classmethod
    def tearDownClass(cls):
        try:
            super().tearDownClass()
        finally:
            cls.folder.cleanup()

    async def test_a_star_lets_every_origin_in(self):
        for origin in ("http://evil.example", "null", None):
            with self.subTest(origin=origin):
                status, body = self.server.upgrade_status(origin=origin)
                self.assertEqual(status, 101, body)
        answer = self.server.get_json("/api/origin?origin=null")
        self.assertEqual((answer["allowed"], answer["policy"]), (True, "any"))

    async def test_the_file_token_authorises_and_is_never_logged_or_shown(self):
        for headers, expected in (({}, 401), ({"Authorization": "Bearer wrong"}, 401),
                                  ({"Authorization": f"Bearer {TOKEN}x"}, 401)):
            status, _, body = self.server.http("POST", "/api/drain", headers=headers, body=b"")
            self.assertEqual(status, expected, body)
            self.assertNotIn(TOKEN.encode(), body)
        pages = [self.server.http("GET", path)[2] for path in ("/api/status", "/metrics")]
        status, _, body = self.server.http(
            "POST", "/api/drain", headers={"Authorization": f"Bearer {TOKEN}"}, body=b"")
        self.assertEqual(status, 200, body)
        self.assertIs(self.server.get_json("/api/status")["draining"], True)
        for page in pages + [self.server.http("GET", "/api/status")[2]]:
            self.assertNotIn(TOKEN.encode(), page)
        # The log is the server's, at trace level, read by the harness's
        # threads: the line may reach them a moment after the answer.
        def logged():
            return "".join(self.server._stdout + self.server._stderr)
        self.server.wait_until(lambda: "operator: drain" in logged(), 10,
                               "the drain in the server's log")
        log = logged()
        self.assertNotIn(TOKEN, log)
        self.assertNotIn(TOKEN[len("marion-file-token-"):], log)


class BadOperatorTokens(unittest.TestCase):
    """Token settings that cannot work are refused before the port opens,
    naming the file and never the token."""

    def run_server(self, args, env=None):
        environment = {k: v for k, v in os.environ.items() if k != "MARION_OPERATOR_TOKEN"}
        environment.update(env or {})
        return subprocess.run([marion_server.SERVER, "--port", "0", "--log-level", "off", *args],
                              capture_output=True, text=True, env=environment,
                              timeout=scaled(30), stdin=subprocess.DEVNULL)

    def test_unreadable_empty_or_doubled_tokens_are_refused_clearly(self):
        with tempfile.TemporaryDirectory(prefix="marion-token-test-") as folder:
            empty = pathlib.Path(folder) / "empty"
            empty.write_text(" \n")
            good = pathlib.Path(folder) / "good"
            good.write_text(TOKEN + "\n")
            spaced = pathlib.Path(folder) / "spaced"
            spaced.write_text(TOKEN + " and more\n")
            missing = pathlib.Path(folder) / "missing"
            cases = [
                ([str(missing)], {}, f"--operator-token-file {missing}: cannot read it"),
                ([folder], {}, f"--operator-token-file {folder}: cannot read it"),
                ([str(empty)], {}, f"--operator-token-file {empty} is empty"),
                ([str(spaced)], {}, "one line of visible ASCII characters without spaces"),
                ([str(good)], {"MARION_OPERATOR_TOKEN": "other"}, "the operator token is given "
                                                                  "twice"),
            ]
            for args, env, expected in cases:
                with self.subTest(file=args[0], env=env):
                    result = self.run_server(["--operator-token-file", *args], env)
                    output = result.stdout + result.stderr
                    self.assertEqual(result.returncode, 1, output)
                    self.assertIn(expected, output)
                    self.assertNotIn("listening on", output)
                    self.assertNotIn(TOKEN, output)


class PrometheusParser(ServerTestCase):
    """The strict parser itself, so that a passing /metrics test means something."""
    SERVER_ARGS = None

    @classmethod
    def setUpClass(cls):
        cls._owns_server = False

    def test_accepts_a_valid_exposition(self):
        text = ('# HELP a_total things\n# TYPE a_total counter\na_total{worker="0"} 3\n'
                'a_total{worker="1"} 4\n# TYPE h histogram\nh_bucket{le="0.1"} 1\n'
                'h_bucket{le="+Inf"} 2\nh_sum 0.3\nh_count 2\n# TYPE g gauge\ng -1.5e3\n')
        families = parse_prometheus(text)
        self.assertEqual(families["a_total"].total(), 7)
        self.assertEqual(families["h"].value("h_count"), 2)

    def test_refuses_what_the_format_forbids(self):
        bad = {
            "TYPE after samples": "a 1\n# TYPE a counter\n",
            "samples apart": "# TYPE a gauge\na{x=\"1\"} 1\n# TYPE b gauge\nb 1\na{x=\"2\"} 1\n",
            "buckets not cumulative": '# TYPE h histogram\nh_bucket{le="1"} 3\n'
                                      'h_bucket{le="+Inf"} 2\nh_sum 1\nh_count 2\n',
            "+Inf not _count": '# TYPE h histogram\nh_bucket{le="+Inf"} 2\nh_sum 1\nh_count 3\n',
            "no +Inf": '# TYPE h histogram\nh_bucket{le="1"} 2\nh_sum 1\nh_count 2\n',
            "bad value": "a one\n",
            "unquoted label": "a{x=1} 1\n",
            "duplicate": "a 1\na 2\n",
            "negative counter": "# TYPE a_total counter\na_total -1\n",
            "no final newline": "a 1",
        }
        for name, text in bad.items():
            with self.subTest(case=name):
                with self.assertRaises(ValueError):
                    parse_prometheus(text)


if __name__ == "__main__":
    marion_server.main()
