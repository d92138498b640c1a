#!/usr/bin/python3
"""Guided tours: one connection presents ({"type":"tour","action":"start"}),
others join by the id and receive the presenter's frames, each rendered once
whatever the number of viewers; a late joiner gets the last frame at once; a
viewer that does not read skips frames instead of holding the tour back or
being closed; the tour ends for every viewer when the presenter leaves.

    /usr/bin/python3 tests/server/test_tours.py --server build/release/server/marion-server
"""
import asyncio
import json
import socket
import time

import marion_server
from marion_server import ServerTestCase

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


async def present(presenter, id, width=160, height=90, **fields):
    """The presenter renders: (frame message, jpeg), past any viewer counts."""
    await presenter.send_json({"type": "render", "id": id, "width": width, "height": height,
                               **fields})
    message, jpeg = await next_of(presenter, "frame")
    assert message["id"] == id, message
    return message, jpeg


class Tours(ServerTestCase):
    # The cache off: every presenter frame is a render, so renders can be
    # counted; a small pending-bytes cap that a viewer queueing every frame
    # would exceed.
    SERVER_ARGS = ("--max-pending-bytes", str(1024 * 1024))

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


if __name__ == "__main__":
    marion_server.main()
