#!/usr/bin/python3
"""The server's limits (docs/protocol.md, "Closing" and "error"), on one server
started with small ones: the connection cap (1013), the render rate
(rate_limited), the idle timeout (1000), the deadline for a request's header
(the connection closed) and a list of allowed origins (HTTP 403).

    /usr/bin/python3 tests/server/test_limits.py --server build/release/server/marion-server
"""
import asyncio
import socket
import time
import urllib.parse

import marion_server
from marion_server import ServerTestCase, connection_refusal, scaled

GOOD_ORIGIN = "http://good.example"
MAX_CONNECTIONS = 2
MAX_RENDER_RATE = 5
IDLE_TIMEOUT_S = 2
HEADER_TIMEOUT_S = 1


class Limits(ServerTestCase):
    SERVER_ARGS = ("--max-connections", str(MAX_CONNECTIONS),
                   "--max-render-rate", str(MAX_RENDER_RATE),
                   "--idle-timeout", str(IDLE_TIMEOUT_S),
                   "--header-timeout", str(HEADER_TIMEOUT_S),
                   "--allowed-origins", GOOD_ORIGIN)

    async def asyncSetUp(self):
        await super().asyncSetUp()
        # Connections of the previous test must be gone before counting new ones.
        self.server.wait_until(lambda: self.server.get_json("/api/status")["connections"] == 0,
                               10, "the previous test's connections to close")

    async def connect(self, **kwargs):
        return await super().connect(origin=GOOD_ORIGIN, **kwargs)

    async def test_welcome_reports_the_limits(self):
        client = await self.connect()
        limits = (await client.hello())["limits"]
        self.assertEqual(limits["max_renders_per_second"], MAX_RENDER_RATE)
        self.assertEqual(limits["idle_timeout_s"], IDLE_TIMEOUT_S)

    async def test_a_disallowed_origin_is_refused_with_403_and_an_allowed_one_renders(self):
        for origin in ("http://evil.example", "http://good.example.evil.example",
                       "https://good.example", "http://good.example:8080", "null"):
            with self.subTest(origin=origin):
                status, body = self.server.upgrade_status(origin=origin)
                self.assertEqual(status, 403, body)
                self.assertTrue(body.strip(), "the 403 has no text body")
                self.assertEqual(await connection_refusal(self.server.ws_url, origin=origin), 403)
        client = await self.connect()
        await client.frame(self.next_id())
        # A list is exactly what is allowed: not the server's own origin.
        status, body = self.server.upgrade_status(origin=f"http://{self.server.host}:{self.server.port}")
        self.assertEqual(status, 403, body)
        self.assertIn(b"not in --allowed-origins", body)
        # A client without Origin is no browser page: let in.
        self.assertIsNone(await connection_refusal(self.server.ws_url))

    async def test_api_origin_judges_by_the_list(self):
        for origin, allowed in ((GOOD_ORIGIN, True), ("http://evil.example", False)):
            with self.subTest(origin=origin):
                answer = self.server.get_json(
                    "/api/origin?origin=" + urllib.parse.quote(origin, safe=""))
                self.assertEqual((answer["origin"], answer["allowed"], answer["policy"]),
                                 (origin, allowed, "list"), answer)

    def open_and_time_close(self, trickle):
        """Seconds until the server closes a connection that sends the start
        of a request and then, if trickle, one more header line every 0.2 s."""
        with socket.create_connection((self.server.host, self.server.port)) as sock:
            started = time.monotonic()
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
            sock.settimeout(0.2)
            deadline = started + scaled(HEADER_TIMEOUT_S + 5)
            line = 0
            while time.monotonic() < deadline:
                try:
                    if not sock.recv(4096):
                        return time.monotonic() - started
                except socket.timeout:
                    pass
                except ConnectionResetError:
                    return time.monotonic() - started
                if trickle:
                    try:
                        sock.sendall(b"X-Trickle-%d: 1\r\n" % line)
                    except (BrokenPipeError, ConnectionResetError):
                        return time.monotonic() - started
                    line += 1
            self.fail(f"the connection is still open after {scaled(HEADER_TIMEOUT_S + 5):.0f} s")

    async def test_a_header_that_trickles_in_is_cut_off_at_the_deadline_as_a_silent_one(self):
        for trickle in (True, False):
            with self.subTest(trickle=trickle):
                waited = await asyncio.to_thread(self.open_and_time_close, trickle)
                self.assertGreaterEqual(waited, HEADER_TIMEOUT_S * 0.75, "closed early")
                self.assertLessEqual(waited, scaled(HEADER_TIMEOUT_S + 1.5), "closed late")
        # A whole request in time is answered (the harness's own, too).
        status, _, _ = self.server.http("GET", "/healthz")
        self.assertEqual(status, 200)

    async def test_the_connection_above_the_cap_is_closed_with_1013(self):
        first, second = await self.connect(), await self.connect()
        await first.hello()
        await second.hello()
        third = await self.connect()
        code, reason, messages = await third.wait_closed(timeout=10)
        self.assertEqual(code, 1013, f"closed with {code} {reason!r} after {messages}")
        self.assertTrue(reason, "1013 without a reason")
        # The two below the cap still work, and closing one frees a place.
        await first.frame(self.next_id())
        await second.close()
        self.server.wait_until(lambda: self.server.get_json("/api/status")["connections"] == 1,
                               10, "the closed connection to be counted out")
        fourth = await self.connect()
        await fourth.frame(self.next_id())

    async def test_a_burst_above_the_rate_is_rate_limited_and_every_id_answered_once(self):
        client = await self.connect()
        ids = [self.next_id() for _ in range(20)]
        for id in ids:
            await client.send_json({"type": "render", "id": id, "width": 160, "height": 90})
        answers = {}
        while len(answers) < len(ids):
            message, _ = await client.recv_message(timeout=30)
            self.assertIn(message["id"], ids, message)
            self.assertNotIn(message["id"], answers, f"second answer for {message['id']}")
            answers[message["id"]] = message
        # Nothing more may come: the next message answers a hello. (No pause
        # to wait for strays: this server closes a silent connection in 2 s.)
        await client.send_json({"type": "hello"})
        message, _ = await client.recv_message()
        self.assertEqual(message["type"], "welcome", f"after every id was answered: {message}")
        kinds = [m["type"] if m["type"] != "error" else m["code"] for m in answers.values()]
        self.assertLessEqual(set(kinds), {"frame", "dropped", "rate_limited"}, kinds)
        self.assertGreaterEqual(kinds.count("rate_limited"), 20 - MAX_RENDER_RATE - 1, kinds)
        self.assertGreaterEqual(kinds.count("frame"), 1, kinds)
        # A second later the rate allows renders again (hellos are not renders
        # and keep the connection from going idle meanwhile).
        for _ in range(3):
            await asyncio.sleep(0.4)
            await client.hello()
        await client.frame(self.next_id())

    async def test_an_idle_connection_is_closed_with_1000(self):
        client = await self.connect()
        started = time.monotonic()
        code, reason, messages = await client.wait_closed(timeout=IDLE_TIMEOUT_S + 8)
        waited = time.monotonic() - started
        self.assertEqual(code, 1000, f"closed with {code} {reason!r} after {messages}")
        self.assertGreaterEqual(waited, IDLE_TIMEOUT_S * 0.75, "closed before the idle timeout")
        self.assertLessEqual(waited, scaled(IDLE_TIMEOUT_S + 3), "closed late")

    async def test_messages_keep_a_connection_open(self):
        client = await self.connect()
        started = time.monotonic()
        while time.monotonic() - started < IDLE_TIMEOUT_S * 2:
            await client.hello()
            await asyncio.sleep(IDLE_TIMEOUT_S / 3)
        self.assertTrue(client.open, "closed although a message came every 0.7 s")
        await client.frame(self.next_id())


if __name__ == "__main__":
    marion_server.main()
