#!/usr/bin/python3
"""The frame cache (--frame-cache-mb): an exact repeat of a render state is
answered from the cache without rendering ("cache": "hit", the same JPEG
bytes); many connections asking for one state at once cost one render (the
others share it); a camera moved beyond the quantisation, or a reload of the
data, is a miss; the cache stays within its bytes; off, frames say nothing.

    /usr/bin/python3 tests/server/test_frame_cache.py --server build/release/server/marion-server
"""
import asyncio

import marion_server
from marion_server import ServerTestCase

TOKEN = "frame-cache-test-token"
CAMERA = {"eye": [0, -30, 12], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 40}


def frames_rendered(server):
    return server.metrics()[0]["marion_frames_total"].total()


class FrameCache(ServerTestCase):
    SERVER_ARGS = ("--frame-cache-mb", "64")
    SERVER_ENV = {"MARION_OPERATOR_TOKEN": TOKEN}

    async def test_an_exact_repeat_is_not_rendered_again(self):
        client = await self.connect()
        params = {"effects.fog": 0.31}
        first, _, first_jpeg = await client.frame(self.next_id(), camera=CAMERA, params=params)
        self.assertEqual(first["cache"], "miss")
        rendered = self.eventually(lambda: frames_rendered(self.server))
        again, _, again_jpeg = await client.frame(self.next_id(), camera=CAMERA, params=params)
        self.assertEqual(again["cache"], "hit")
        self.assertEqual(again_jpeg, first_jpeg)
        self.assertEqual(again["render_ms"], 0)
        self.assertEqual(frames_rendered(self.server), rendered)
        # A default named explicitly is the same state.
        default = {"effects.fog": 0.31, "membrane.visible": True}
        named, _, _ = await client.frame(self.next_id(), camera=CAMERA, params=default)
        self.assertEqual(named["cache"], "hit")
        # Float noise far below the quantisation (1e-5 of the cell) is too.
        jitter = dict(CAMERA, eye=[1e-9, -30.0000000001, 12])
        noisy, _, _ = await client.frame(self.next_id(), camera=jitter, params=params)
        self.assertEqual(noisy["cache"], "hit")

    async def test_anything_that_changes_the_pixels_is_a_miss(self):
        client = await self.connect()
        params = {"effects.fog": 0.17}
        base, _, _ = await client.frame(self.next_id(), camera=CAMERA, params=params)
        changes = [
            {"camera": dict(CAMERA, eye=[0, -30, 12.01]), "params": params},
            {"camera": CAMERA, "params": {"effects.fog": 0.18}},
            {"camera": CAMERA, "params": params, "quality": 50},
            {"camera": CAMERA, "params": params, "preset": "low"},
            {"camera": CAMERA, "params": params, "width": 162},
        ]
        for change in changes:
            with self.subTest(change=change):
                fields = dict(change)
                width = fields.pop("width", 160)
                message, _, _ = await client.frame(self.next_id(), width=width, **fields)
                self.assertEqual(message["cache"], "miss", message)

    async def test_a_crowd_asking_for_one_view_costs_one_render(self):
        clients = [await self.connect() for _ in range(20)]
        rendered = self.eventually(lambda: frames_rendered(self.server))
        params = {"effects.fog": 0.42, "effects.ambient_occlusion": 0.3}
        ids = [self.next_id() for _ in clients]
        await asyncio.gather(*(c.send_json({"type": "render", "id": i, "width": 320,
                                            "height": 180, "camera": CAMERA, "params": params})
                               for c, i in zip(clients, ids)))
        answers = await asyncio.gather(*(c.recv_message() for c in clients))
        kinds = [message.get("cache", message["type"]) for message, _ in answers]
        self.assertEqual(kinds.count("miss"), 1, kinds)
        self.assertTrue(all(k in ("hit", "shared", "miss") for k in kinds))
        for (message, jpeg), id in zip(answers, ids):
            self.assertEqual(message["id"], id)
            self.assertEqual(jpeg, answers[0][1])
        self.assertEqual(self.eventually(lambda: frames_rendered(self.server)), rendered + 1)
        stats = self.server.get_json("/api/status")["frame_cache"]
        self.assertEqual(stats["in_flight"], 0)

    async def test_a_newer_render_replaces_a_shared_one(self):
        # Two connections: one leads a large render, the other joins it and
        # then asks for something else; the joined one is answered dropped.
        leader, follower = await self.connect(), await self.connect()
        params = {"effects.fog": 0.55}
        big = {"width": 1280, "height": 720, "camera": CAMERA, "params": params}
        lead_id, join_id, next_id = self.next_id(), self.next_id(), self.next_id()
        await leader.send_json({"type": "render", "id": lead_id, **big})
        await asyncio.sleep(0.05)
        await follower.send_json({"type": "render", "id": join_id, **big})
        await follower.send_json({"type": "render", "id": next_id, "width": 160, "height": 90})
        answers = {}
        while next_id not in answers or join_id not in answers:
            message, _ = await follower.recv_message()
            answers[message["id"]] = message
        self.assertEqual(answers[next_id]["type"], "frame")
        # Either it was dropped (still waiting) or it had been answered.
        self.assertIn(answers[join_id]["type"], ("dropped", "frame"))
        message, _ = await leader.recv_message()
        self.assertEqual((message["type"], message["id"]), ("frame", lead_id))

    async def test_a_reload_of_the_data_invalidates_the_cache(self):
        client = await self.connect()
        params = {"effects.fog": 0.23}
        await client.frame(self.next_id(), camera=CAMERA, params=params)
        hit, _, _ = await client.frame(self.next_id(), camera=CAMERA, params=params)
        self.assertEqual(hit["cache"], "hit")
        generation = self.server.get_json("/api/status")["frame_cache"]["generation"]
        version = self.server.get_json("/api/status")["dataset"]["version"]
        status, _, body = self.server.http(
            "POST", "/api/reload", headers={"Authorization": f"Bearer {TOKEN}"}, body=b"")
        self.assertEqual(status, 202, body)
        self.server.wait_until(
            lambda: self.server.get_json("/api/status")["dataset"]["version"] > version, 120,
            "the reloaded dataset")
        self.assertGreater(self.server.get_json("/api/status")["frame_cache"]["generation"],
                           generation)
        after, _, _ = await client.frame(self.next_id(), camera=CAMERA, params=params)
        self.assertEqual(after["cache"], "miss")


class BoundedCache(ServerTestCase):
    # About 20 small frames' worth.
    SERVER_ARGS = ("--frame-cache-mb", "0.02")

    async def test_the_cache_stays_within_its_bytes(self):
        client = await self.connect()
        for i in range(40):
            await client.frame(self.next_id(), camera=CAMERA, params={"effects.fog": i / 100})
        stats = self.server.get_json("/api/status")["frame_cache"]
        self.assertLessEqual(stats["bytes"], stats["capacity_bytes"])
        self.assertGreater(stats["evictions"], 0)
        self.assertGreater(stats["entries"], 0)
        metrics = self.server.metrics()[0]
        self.assertEqual(metrics["marion_frame_cache_evictions_total"].total(), stats["evictions"])
        self.assertEqual(metrics["marion_frame_cache_bytes"].total(), stats["bytes"])
        # The most recent is still there, the first long gone.
        recent, _, _ = await client.frame(self.next_id(), camera=CAMERA,
                                          params={"effects.fog": 0.39})
        self.assertEqual(recent["cache"], "hit")
        first, _, _ = await client.frame(self.next_id(), camera=CAMERA,
                                         params={"effects.fog": 0.0})
        self.assertEqual(first["cache"], "miss")


class NoCache(ServerTestCase):
    SERVER_ARGS = ("--frame-cache-mb", "0")

    async def test_every_render_is_rendered(self):
        client = await self.connect()
        rendered = self.eventually(lambda: frames_rendered(self.server))
        for _ in range(3):
            message, _, _ = await client.frame(self.next_id(), camera=CAMERA)
            self.assertNotIn("cache", message)
        self.assertEqual(self.eventually(lambda: frames_rendered(self.server)), rendered + 3)
        self.assertIsNone(self.server.get_json("/api/status")["frame_cache"])


if __name__ == "__main__":
    marion_server.main()
