#!/usr/bin/python3
"""Stopping marion-server (docs/protocol.md, "Closing" and operator actions):
POST /api/drain with and without the operator token, renders refused with
shutting_down while draining, and SIGTERM with clients connected and renders
queued: every render answered, every WebSocket closed with 1001, exit code 0;
the port file (--port-file, MARION_PORT_FILE) names the port bound and is
removed at exit. Each class starts its own server, since both end it.

    /usr/bin/python3 tests/server/test_shutdown.py --server build/release/server/marion-server
"""
import asyncio
import os
import pathlib
import signal
import subprocess
import tempfile
import unittest

import marion_server
from marion_server import ServerTestCase, scaled

TOKEN = "marion-test-token-3e1f"
# The servers' port files (the harness starts them with --port 0).
PORT_FILES = tempfile.TemporaryDirectory(prefix="marion-port-file-")
DRAIN_PORT_FILE = pathlib.Path(PORT_FILES.name) / "drain.port"
SIGTERM_PORT_FILE = pathlib.Path(PORT_FILES.name) / "sigterm.port"


async def answers_until_closed(client, ids, timeout=60):
    """Reads until the server closes; returns ({id: message}, close code, reason),
    asserting that nothing but one answer per id in ids arrives."""
    code, reason, messages = await client.wait_closed(timeout)
    answers = {}
    for message, _ in messages:
        if message["id"] not in ids or message["id"] in answers:
            raise AssertionError(f"unexpected {message} (ids {ids}, answered {answers})")
        answers[message["id"]] = message
    return answers, code, reason


class Drain(ServerTestCase):
    SERVER_ENV = {"MARION_OPERATOR_TOKEN": TOKEN, "MARION_PORT_FILE": str(DRAIN_PORT_FILE)}

    async def test_drain_needs_the_token_then_refuses_renders_and_sigterm_closes_with_1001(self):
        server = self.server
        self.assertEqual(DRAIN_PORT_FILE.read_text(), f"{server.port}\n")
        for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": f"Basic {TOKEN}"},
                        {"Authorization": f"Bearer {TOKEN}x"}, {"Authorization": TOKEN}):
            with self.subTest(headers=headers):
                status, _, body = server.http("POST", "/api/drain", headers=headers, body=b"")
                self.assertEqual(status, 401, body)
        status, _, body = server.http("POST", "/api/reload", headers={"Authorization": "Bearer x"},
                                      body=b"")
        self.assertEqual(status, 401, body)
        self.assertEqual(server.http("GET", "/readyz")[0], 200, "a refused drain drained")

        client = await self.connect()
        await client.frame(self.next_id())
        # A render in the queue when the drain starts is still answered.
        queued = self.next_id()
        await client.send_json({"type": "render", "id": queued, "width": 640, "height": 360})
        status, _, body = server.http("POST", "/api/drain",
                                      headers={"Authorization": f"Bearer {TOKEN}"}, body=b"")
        self.assertTrue(200 <= status < 300, f"drain with the token: {status} {body!r}")
        message, _ = await client.recv_message(timeout=60)
        self.assertEqual(message["id"], queued)
        self.assertTrue(message["type"] == "frame" or message.get("code") == "shutting_down",
                        message)

        self.assertEqual(server.http("GET", "/readyz")[0], 503, "/readyz while draining")
        self.assertEqual(server.http("GET", "/healthz")[0], 200, "/healthz while draining")
        self.assertIs(server.get_json("/api/status")["draining"], True)
        status, body = server.upgrade_status()
        self.assertEqual(status, 503, "a new WebSocket while draining (a proxy tries the next "
                         f"instance): {body!r}")
        refused = self.next_id()
        message, _ = await client.render(refused)
        self.assertEqual((message["type"], message.get("code")), ("error", "shutting_down"),
                         message)

        server.signal(signal.SIGTERM)
        answers, code, reason = await answers_until_closed(client, [], timeout=30)
        self.assertEqual(code, 1001, f"closed with {code} {reason!r}")
        self.assertEqual(server.wait(), 0, server.output())
        self.assertFalse(DRAIN_PORT_FILE.exists(), "the port file is left after the exit")


class Sigterm(ServerTestCase):
    SERVER_ARGS = ("--port-file", str(SIGTERM_PORT_FILE))

    async def test_sigterm_answers_every_queued_render_and_closes_every_connection_with_1001(self):
        self.assertEqual(SIGTERM_PORT_FILE.read_text(), f"{self.server.port}\n")
        idle = await self.connect()
        await idle.hello()
        busy = await self.connect()
        ids = [self.next_id() for _ in range(3)]
        read = self.server.render_requests()
        for id in ids:
            await busy.send_json({"type": "render", "id": id, "width": 640, "height": 360})
        await asyncio.to_thread(self.server.wait_until_read, len(ids), read)
        self.server.signal(signal.SIGTERM)
        (answers, code, reason), (_, idle_code, idle_reason) = await asyncio.gather(
            answers_until_closed(busy, ids), answers_until_closed(idle, []))
        self.assertEqual(sorted(answers), sorted(ids), f"unanswered: {set(ids) - set(answers)}")
        for message in answers.values():
            self.assertTrue(message["type"] in ("frame", "dropped")
                            or message.get("code") == "shutting_down", message)
        self.assertEqual(code, 1001, f"busy connection closed with {code} {reason!r}")
        self.assertEqual(idle_code, 1001,
                         f"idle connection closed with {idle_code} {idle_reason!r}")
        exit_code = self.server.wait()
        self.assertEqual(exit_code, 0, self.server.output())
        self.assertFalse(SIGTERM_PORT_FILE.exists(), "the port file is left after the exit")


class Reload(ServerTestCase):
    """POST /api/reload: the dataset is processed again in the background and
    the workers swap to it between frames; the version goes up, renders go on
    throughout, and a second reload while one runs is refused with 409."""
    SERVER_ENV = {"MARION_OPERATOR_TOKEN": TOKEN}

    async def test_reload_bumps_the_dataset_version_and_renders_go_on(self):
        server = self.server
        client = await self.connect()
        before = (await client.hello())["dataset"]
        await client.frame(self.next_id())
        auth = {"Authorization": f"Bearer {TOKEN}"}
        status, _, body = server.http("POST", "/api/reload", headers=auth, body=b"")
        self.assertEqual(status, 202, body)
        # Renders are served while the reload runs.
        await client.frame(self.next_id())
        server.wait_until(lambda: server.get_json("/api/status")["dataset"]["version"]
                          == before["version"] + 1 and not server.get_json("/api/status")[
                              "reloading"], marion_server.scaled(60), "the reload to finish")
        after = (await client.hello())["dataset"]
        self.assertEqual(after, {"name": before["name"], "version": before["version"] + 1})
        self.assertIsNone(server.get_json("/api/status")["last_error"])
        await client.frame(self.next_id())

    async def test_a_reload_during_a_reload_is_refused(self):
        server = self.server
        auth = {"Authorization": f"Bearer {TOKEN}"}
        server.wait_until(lambda: not server.get_json("/api/status")["reloading"],
                          marion_server.scaled(60), "an earlier reload to finish")
        first = server.http("POST", "/api/reload", headers=auth, body=b"")[0]
        second, _, body = server.http("POST", "/api/reload", headers=auth, body=b"")
        self.assertEqual(first, 202)
        # The reload of the built-in cell takes far longer than one request
        # (it reads the processed-data cache at the least).
        self.assertEqual(second, 409, body)
        server.wait_until(lambda: not server.get_json("/api/status")["reloading"],
                          marion_server.scaled(60), "the reload to finish")


class BadPortFile(unittest.TestCase):
    def test_a_port_file_that_cannot_be_written_stops_the_start_with_a_clear_error(self):
        missing = pathlib.Path(PORT_FILES.name) / "no-such-folder" / "port"
        result = subprocess.run(
            [marion_server.SERVER, "--port", "0", "--host", "127.0.0.1", "--port-file",
             str(missing)], env=os.environ, capture_output=True, text=True, timeout=scaled(60))
        self.assertEqual(result.returncode, 1, result.stderr)
        self.assertIn("--port-file: ", result.stderr)
        self.assertIn(str(missing.parent), result.stderr)
        self.assertNotIn("listening on", result.stdout)


if __name__ == "__main__":
    marion_server.main()
