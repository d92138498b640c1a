#!/usr/bin/python3
"""Guided tours: one connection presents ({"type":"tour","action":"start"}),
others join by the id and receive the presenter's frames, each rendered once
whatever the number of viewers; a late joiner gets the last frame at once; a
viewer that does not read skips frames instead of holding the tour back or
being closed; the tour ends for every viewer when the presenter leaves. A
tour's id may be derived from its presenter's key: then only that key
presents it, and a presenter whose connection is lost can resume it within
--tour-grace while its viewers wait.

    /usr/bin/python3 tests/server/test_tours.py --server build/release/server/marion-server
"""
import asyncio
import hashlib
import json
import secrets
import socket
import time

import marion_server
from marion_server import Client, ServerTestCase, scaled

CAMERA = {"eye": [0, -30, 12], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 40}


def frames_rendered(server):
    return server.metrics()[0]["marion_frames_total"].total()


async def tour(client, action, **fields):
    await client.send_json({"type": "tour", "action": action, **fields})
    message, _ = await client.recv_message()
    return message


async def next_of(client, kind, timeout=30):
    """The next message of `kind`, skipping others (viewer counts)."""
    while True:
        message, jpeg = await client.recv_message(timeout)
        if message["type"] == kind:
            return message, jpeg


async def tour_action(client, action):
    """The next tour message of `action`, past viewer counts."""
    while True:
        message, _ = await next_of(client, "tour")
        if message["action"] in (action, "ended"):
            return message


async def present(presenter, id, width=160, height=90, **fields):
    """The presenter renders: (frame message, jpeg), past any viewer counts."""
    await presenter.send_json({"type": "render", "id": id, "width": width, "height": height,
                               **fields})
    message, jpeg = await next_of(presenter, "frame")
    assert message["id"] == id, message
    return message, jpeg


def tour_of(key):
    """The id of the tour a key presents: its SHA-256's first 16 hex digits."""
    return hashlib.sha256(key.encode()).hexdigest()[:16]


# How long a keyed tour waits for its presenter (scaled under sanitizers).
GRACE_S = 1.0


class Tours(ServerTestCase):
    # The cache off: every presenter frame is a render, so renders can be
    # counted; a small pending-bytes cap that a viewer queueing every frame
    # would exceed.
    SERVER_ARGS = ()

    @classmethod
    def setUpClass(cls):
        cls.SERVER_ARGS = ("--max-pending-bytes", str(1024 * 1024),
                           "--tour-grace", str(scaled(GRACE_S)))
        super().setUpClass()

    async def connect_to(self, tour_id):
        """A connection to /ws?tour=ID, as the web client opens one."""
        client = await Client.connect(f"{self.server.ws_url}?tour={tour_id}")
        self._clients.append(client)
        return client

    async def test_viewers_get_every_frame_rendered_once(self):
        presenter = await self.connect()
        started = await tour(presenter, "start")
        self.assertEqual(started["action"], "started")
        self.assertRegex(started["tour"], "^[0-9a-f]{16}$")
        viewers = [await self.connect() for _ in range(3)]
        for count, viewer in enumerate(viewers, 1):
            joined = await tour(viewer, "join", tour=started["tour"])
            self.assertEqual((joined["action"], joined["viewers"]), ("joined", count))
            told, _ = await next_of(presenter, "tour")
            self.assertEqual((told["action"], told["viewers"]), ("viewers", count))
        rendered = self.eventually(lambda: frames_rendered(self.server))
        sent = []
        for i in range(5):
            message, _, jpeg = await presenter.frame(
                self.next_id(), camera=dict(CAMERA, eye=[i, -30, 12]))
            self.assertNotIn("tour", message)
            sent.append((message["id"], jpeg))
        for viewer in viewers:
            for id, jpeg in sent:
                message, got = await next_of(viewer, "frame")
                self.assertEqual((message["id"], message["tour"]), (id, started["tour"]))
                self.assertEqual(got, jpeg)
        self.assertEqual(self.eventually(lambda: frames_rendered(self.server)), rendered + 5)
        metrics = self.server.metrics()[0]
        self.assertEqual(metrics["marion_tour_viewers"].total(), 3)

        # A viewer does not render its own views while it watches.
        message, _ = await viewers[0].render(self.next_id())
        self.assertEqual(message["code"], "in_tour")
        # A late joiner sees the tour's last frame at once.
        late = await self.connect()
        await tour(late, "join", tour=started["tour"])
        message, got = await next_of(late, "frame")
        self.assertEqual((message["id"], got), sent[-1])

        # The presenter leaves: the tour ends for everyone.
        ended = await tour(presenter, "leave")
        while ended["type"] != "tour" or ended["action"] != "ended":
            ended, _ = await presenter.recv_message()
        for viewer in viewers + [late]:
            message, _ = await next_of(viewer, "tour")
            self.assertEqual(message["action"], "ended")
            self.assertIn("ended the tour", message["reason"])
            await viewer.frame(self.next_id())  # free to render again
        message = await tour(viewers[0], "join", tour=started["tour"])
        self.assertEqual(message["code"], "unknown_tour")

    async def test_a_presenter_that_disconnects_ends_its_tour(self):
        presenter = await self.connect()
        started = await tour(presenter, "start")
        viewer = await self.connect()
        await tour(viewer, "join", tour=started["tour"])
        await presenter.close()
        message, _ = await next_of(viewer, "tour")
        self.assertEqual(message["action"], "ended")
        self.assertIn("presenter left", message["reason"])

    async def test_bad_tour_messages_are_clear_errors(self):
        client = await self.connect()
        cases = [
            ({"action": "join"}, "missing_field"),
            ({"action": "join", "tour": 7}, "bad_type"),
            ({"action": "join", "tour": "0123456789abcdef"}, "unknown_tour"),
            ({"action": "dance"}, "out_of_range"),
            ({}, "missing_field"),
        ]
        for fields, code in cases:
            with self.subTest(fields=fields):
                await client.send_json({"type": "tour", **fields})
                message, _ = await client.recv_message()
                self.assertEqual(message["type"], "error", message)
                self.assertEqual(message["code"], code, message)
        left = await tour(client, "leave")
        self.assertEqual((left["action"], left["tour"]), ("left", None))
        started = await tour(client, "start")
        again = await tour(client, "start")
        self.assertEqual(again["tour"], started["tour"])
        message = await tour(client, "join", tour=started["tour"])
        self.assertEqual(message["code"], "in_tour")

    async def test_a_viewer_that_does_not_read_skips_frames(self):
        presenter = await self.connect()
        started = await tour(presenter, "start")
        fast = await self.connect()
        await tour(fast, "join", tour=started["tour"])
        # A viewer with a tiny receive window that never reads after joining.
        slow, _ = marion_server.raw_ws_connect(self.server.host, self.server.port,
                                               receive_buffer=4096)
        payload = json.dumps({"type": "tour", "action": "join", "tour": started["tour"]})
        slow.sendall(marion_server.raw_ws_frame(0x1, payload.encode()))
        self.server.wait_until(
            lambda: self.server.metrics()[0]["marion_tour_viewers"].total() == 2, 10,
            "the slow viewer to join")
        # Large, detailed frames: 20 of them are several MiB, far above the
        # 1 MiB a connection may have unsent.
        frames = 20
        total = 0
        for i in range(frames):
            message, jpeg = await present(
                presenter, self.next_id(), width=1280, height=720, quality=100,
                camera=dict(CAMERA, eye=[i * 0.5, -30, 12]))
            total += len(jpeg)
        self.assertGreater(total, 2 * 1024 * 1024)
        for _ in range(frames):
            await next_of(fast, "frame")
        skipped = self.server.metrics()[0]["marion_tour_frames_skipped_total"].total()
        self.assertGreater(skipped, 0)
        # Still connected and still a viewer: skipping kept it under the cap.
        self.assertEqual(self.server.metrics()[0]["marion_tour_viewers"].total(), 2)
        slow.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
        slow.close()


    async def test_only_the_key_presents_its_tour(self):
        # The id is the key's SHA-256 (keys of one, two and three blocks).
        for length in (32, 60, 128):
            key = secrets.token_urlsafe(length)[:length]
            client = await self.connect()
            started = await tour(client, "start", key=key)
            self.assertEqual((started["action"], started["tour"]), ("started", tour_of(key)))
            await client.close()
        key = secrets.token_hex(16)
        tour_id = tour_of(key)
        # Where the tour does not run, who knows only the id cannot start it.
        for fields in ({}, {"key": secrets.token_hex(16)}):
            intruder = await self.connect_to(tour_id)
            refused = await tour(intruder, "start", **fields)
            self.assertEqual((refused["type"], refused["code"]), ("error", "bad_key"), refused)
            self.assertIn(tour_id, refused["message"])
        for fields, code in (({"key": 7}, "bad_type"), ({"key": "short"}, "out_of_range")):
            refused = await tour(intruder, "start", **fields)
            self.assertEqual(refused["code"], code, refused)
        presenter = await self.connect_to(tour_id)
        self.assertEqual((await tour(presenter, "start", key=key))["tour"], tour_id)
        # The key takes over from a connection not yet seen to close.
        viewer = await self.connect_to(tour_id)
        await tour(viewer, "join", tour=tour_id)
        again = await self.connect_to(tour_id)
        started = await tour(again, "start", key=key)
        self.assertEqual((started["action"], started["tour"], started["viewers"]),
                         ("started", tour_id, 1))
        ended = await tour_action(presenter, "ended")
        self.assertIn("another connection", ended["reason"])
        message, _ = await present(again, self.next_id())
        got, _ = await next_of(viewer, "frame")
        self.assertEqual(got["id"], message["id"])
        # A leave still ends it at once.
        await again.send_json({"type": "tour", "action": "leave"})
        ended, _ = await next_of(viewer, "tour")
        self.assertEqual(ended["action"], "ended")
        self.assertIn("ended the tour", ended["reason"])

    async def test_a_presenter_back_within_the_grace_resumes_its_tour(self):
        key = secrets.token_hex(16)
        tour_id = tour_of(key)
        presenter = await self.connect_to(tour_id)
        await tour(presenter, "start", key=key)
        viewer = await self.connect_to(tour_id)
        await tour(viewer, "join", tour=tour_id)
        sent, _ = await present(presenter, self.next_id())
        await next_of(viewer, "frame")

        # Only the presenter's connection drops: the viewer waits.
        lost = time.monotonic()
        await presenter.close()
        waiting, _ = await next_of(viewer, "tour")
        self.assertEqual((waiting["action"], waiting["tour"]), ("waiting", tour_id))
        self.assertAlmostEqual(waiting["grace_s"], scaled(GRACE_S))
        # Meanwhile a viewer who tries to present it is refused, and one who
        # joins is told it waits (after the tour's last frame).
        refused = await tour(viewer, "start", key=secrets.token_hex(16))
        self.assertEqual(refused["code"], "in_tour")
        intruder = await self.connect_to(tour_id)
        refused = await tour(intruder, "start", key=secrets.token_hex(16))
        self.assertEqual(refused["code"], "bad_key")
        late = await self.connect_to(tour_id)
        self.assertEqual((await tour(late, "join", tour=tour_id))["viewers"], 2)
        self.assertEqual((await next_of(late, "frame"))[0]["id"], sent["id"])
        self.assertEqual((await next_of(late, "tour"))[0]["action"], "waiting")

        # The presenter is back with its key: the tour goes on.
        presenter = await self.connect_to(tour_id)
        started = await tour(presenter, "start", key=key)
        self.assertLess(time.monotonic() - lost, scaled(GRACE_S), "too slow to test the grace")
        self.assertEqual((started["action"], started["tour"], started["viewers"]),
                         ("started", tour_id, 2))
        for client in (viewer, late):
            resumed, _ = await next_of(client, "tour")
            self.assertEqual((resumed["action"], resumed["viewers"]), ("resumed", 2))
        message, jpeg = await present(presenter, self.next_id())
        for client in (viewer, late):
            got, got_jpeg = await next_of(client, "frame")
            self.assertEqual((got["id"], got["tour"], got_jpeg), (message["id"], tour_id, jpeg))

        # Lost again and not back: after the grace the tour ends (the first
        # loss's timer, cancelled, ends nothing early).
        await presenter.close()
        lost = time.monotonic()
        self.assertEqual((await next_of(viewer, "tour"))[0]["action"], "waiting")
        ended, _ = await next_of(viewer, "tour", timeout=10)
        self.assertGreaterEqual(time.monotonic() - lost, scaled(GRACE_S) * 0.9)
        self.assertEqual(ended["action"], "ended")
        self.assertIn("did not come back", ended["reason"])
        message = await tour(viewer, "join", tour=tour_id)
        self.assertEqual(message["code"], "unknown_tour")


if __name__ == "__main__":
    marion_server.main()
