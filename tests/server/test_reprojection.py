#!/usr/bin/python3
"""The smart cache (--reproject, --deadline-ms): a render whose state is cached
but for a nearby camera is answered first by that frame warped to its camera
("cache": "reprojected"), then by its exact frame unless a newer render
replaces it; never for another state, a camera beyond the tolerance, or with
--reproject busy on an idle server. Under --deadline-ms a render the cost
table predicts would miss the deadline comes back at a lower preset, warped
when even the lowest misses, refused as overloaded when nothing fits.

    /usr/bin/python3 tests/server/test_reprojection.py --server build/release/server/marion-server
"""
import json
import math
import pathlib
import tempfile

import marion_server
from marion_server import MarionServer, ServerTestCase, decode_jpeg, psnr

CAMERA = {"eye": [0, -30, 12], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 40}
# An orbit about z moves this eye, 21.8 degrees above the target's plane,
# through this angle per degree of azimuth.
ELEVATED = math.cos(math.atan(12 / 30))
WIDTH, HEIGHT = 320, 180
CACHED = ("--frame-cache-mb", "64")
# Every render holds its worker for a second first: a saturated server.
STALLED = {"MARION_FAULTS": "render-stall:times=0"}


def orbited(degrees, camera=CAMERA):
    return marion_server.orbited(camera, degrees)


def reprojected_total(server):
    return server.metrics()[0]["marion_reprojected_total"].total()


async def answers_of(client, id, count):
    """The next `count` answers (provisional ones included), which must all be
    for render `id`."""
    answers = []
    for _ in range(count):
        message, jpeg = await client.recv_answer(provisional=True)
        if message.get("id") != id:
            raise AssertionError(f"render {id}: an answer for {message.get('id')}: {message}")
        answers.append((message, jpeg))
    return answers


class InOrder:
    """Renders sent on several connections, each read by the server before
    the next is sent, so they queue in that order."""

    async def send_in_order(self, client, id, width=WIDTH, height=HEIGHT, **fields):
        since = self.server.render_requests()
        await client.send_json({"type": "render", "id": id, "width": width, "height": height,
                                **fields})
        self.server.wait_until_read(1, since)


class BusyIdle(ServerTestCase):
    SERVER_ARGS = CACHED  # --reproject busy is the default

    async def test_an_idle_server_never_reprojects(self):
        client = await self.connect()
        for step in range(5):
            message, _ = await client.render(self.next_id(), WIDTH, HEIGHT,
                                             camera=orbited(0.5 * step))
            self.assertEqual(message["type"], "frame")
            self.assertEqual(message["cache"], "miss", message)
        self.assertEqual(client.provisional, [])
        self.assertEqual(reprojected_total(self.server), 0)
        # Idle, no frame keeps its depth (2 bytes a pixel): only the JPEGs.
        cache = self.server.get_json("/api/status")["frame_cache"]
        self.assertEqual(cache["entries"], 5)
        self.assertLess(cache["bytes"], 5 * WIDTH * HEIGHT * 2)


class BusySaturated(InOrder, ServerTestCase):
    SERVER_ARGS = CACHED
    SERVER_ENV = STALLED

    async def source(self, first, second):
        """The frame of CAMERA cached with its depth: busy keeps depth only
        while renders wait, so it is rendered behind another one."""
        far, source = self.next_id(), self.next_id()
        await self.send_in_order(first, far, camera=orbited(40))
        await self.send_in_order(second, source, camera=CAMERA)
        await answers_of(first, far, 1)
        (message, _), = await answers_of(second, source, 1)
        self.assertIn(message["cache"], ("miss", "hit"))  # hit: kept by a test before

    async def test_a_waiting_render_is_warped_then_rendered_exactly(self):
        first = await self.connect()
        second = await self.connect()
        await self.source(first, second)
        # The first connection's render holds the worker; the second's waits
        # behind it, so it is warped from the source first.
        busy = self.next_id()
        await self.send_in_order(first, busy, camera=orbited(0.7))
        waiting = self.next_id()
        await self.send_in_order(second, waiting, camera=orbited(1.5))
        (warped, warped_jpeg), (exact, exact_jpeg) = await answers_of(second, waiting, 2)
        self.assertEqual(warped["cache"], "reprojected", warped)
        self.assertAlmostEqual(warped["reproject_deg"], 1.5 * ELEVATED, delta=0.01)
        self.assertAlmostEqual(warped["reproject_dolly"], 0, delta=1e-3)
        self.assertLess(warped["render_ms"], 1000, "a warp does not wait for the stalled render")
        self.assertEqual(exact["cache"], "miss", exact)
        # The warp is close to the exact frame: within the study's floor for
        # 2 degrees (bench/README.md, "Reprojection"), above the frame it
        # was warped from.
        warped_pixels = decode_jpeg(warped_jpeg, WIDTH, HEIGHT)
        exact_pixels = decode_jpeg(exact_jpeg, WIDTH, HEIGHT)
        self.assertGreater(psnr(warped_pixels, exact_pixels), 20.0)
        (busy_answer, _), = await answers_of(first, busy, 1)
        self.assertEqual(busy_answer["cache"], "miss")
        self.assertEqual(first.provisional, [], "the render that found the worker idle")

    async def test_a_warp_is_followed_by_the_exact_frame_or_by_dropped(self):
        first, second, third = [await self.connect() for _ in range(3)]
        await self.source(first, second)
        # The worker renders the first's; the third's and then the second's
        # wait, each warped when the worker is between frames.
        busy, filler, replaced = self.next_id(), self.next_id(), self.next_id()
        await self.send_in_order(first, busy, camera=orbited(-0.8))
        await self.send_in_order(third, filler, camera=orbited(-1.2))
        await self.send_in_order(second, replaced, camera=orbited(1.0))
        (warped, _), = await answers_of(second, replaced, 1)
        self.assertEqual(warped["cache"], "reprojected")
        # Dragging on while the third's render holds the worker: the next
        # view replaces the one still waiting, which is answered dropped,
        # never with its exact frame.
        newest = self.next_id()
        await second.send_json({"type": "render", "id": newest, "width": WIDTH,
                                "height": HEIGHT, "camera": orbited(1.3)})
        dropped, _ = await second.recv_answer(provisional=True)
        self.assertEqual(dropped, {"type": "dropped", "id": replaced, "replaced_by": newest})
        (again, _), (exact, _) = await answers_of(second, newest, 2)
        self.assertEqual(again["cache"], "reprojected")
        self.assertEqual(exact["cache"], "miss")
        await answers_of(first, busy, 1)
        self.assertEqual([m["cache"] for m, _ in await answers_of(third, filler, 2)],
                         ["reprojected", "miss"])


class Always(ServerTestCase):
    SERVER_ARGS = CACHED + ("--reproject", "always")

    async def frame_and_warps(self, client, **fields):
        """Renders and returns its exact answer and the warps before it."""
        before = len(client.provisional)
        message, _ = await client.render(self.next_id(), WIDTH, HEIGHT, **fields)
        self.assertEqual(message["type"], "frame")
        return message, client.provisional[before:]

    async def test_only_the_camera_within_the_tolerance_reprojects(self):
        client = await self.connect()
        params = {"effects.fog": 0.3}
        source, warps = await self.frame_and_warps(client, camera=CAMERA, params=params)
        self.assertEqual((source["cache"], warps), ("miss", []))
        # A nearby camera, same state: warped first.
        near, warps = await self.frame_and_warps(client, camera=orbited(1.0), params=params)
        self.assertEqual(near["cache"], "miss")
        self.assertEqual([w["cache"] for w, _ in warps], ["reprojected"])
        # Beyond the tolerance (2 degrees by default): rendered, not warped.
        far, warps = await self.frame_and_warps(client, camera=orbited(5.0), params=params)
        self.assertEqual((far["cache"], warps), ("miss", []))
        # Any other parameter is another state: never warped.
        other, warps = await self.frame_and_warps(client, camera=orbited(0.5),
                                                  params={"effects.fog": 0.31})
        self.assertEqual((other["cache"], warps), ("miss", []))
        # Nor another size, JPEG quality or preset.
        for change in ({"quality": 60}, {"preset": "low"}):
            with self.subTest(change=change):
                moved, warps = await self.frame_and_warps(client, camera=orbited(0.5),
                                                          params=params, **change)
                self.assertEqual((moved["cache"], warps), ("miss", []))
        # An exact repeat is a hit, nothing to warp.
        hit, warps = await self.frame_and_warps(client, camera=CAMERA, params=params)
        self.assertEqual((hit["cache"], warps), ("hit", []))

    async def test_hard_cameras_warp_or_render_but_never_fail(self):
        client = await self.connect()
        # An empty view (looking away from the cell), then a step from it.
        away = {"eye": [0, -30, 12], "target": [0, -60, 12], "up": [0, 0, 1], "fov_deg": 40}
        await self.frame_and_warps(client, camera=away)
        message, warps = await self.frame_and_warps(client, camera=orbited(1.0, away))
        self.assertEqual(message["cache"], "miss")
        # A camera inside the cell, then a dolly that moves the near plane
        # through what surrounds it.
        inside = {"eye": [0, -2, 1], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 60}
        await self.frame_and_warps(client, camera=inside)
        closer = dict(inside, eye=[0, -1.85, 0.925])
        message, warps = await self.frame_and_warps(client, camera=closer)
        self.assertEqual(message["cache"], "miss")
        for warp, jpeg in warps:
            decode_jpeg(jpeg, WIDTH, HEIGHT)
            self.assertGreater(warp["reproject_dolly"], 0.05)
        status = self.server.get_json("/api/status")
        self.assertEqual(sum(w["errors"] for w in status["workers"]), 0)


class Off(InOrder, ServerTestCase):
    SERVER_ARGS = CACHED + ("--reproject", "off")
    SERVER_ENV = STALLED

    async def test_off_never_reprojects_even_when_saturated(self):
        first = await self.connect()
        second = await self.connect()
        await first.frame(self.next_id(), WIDTH, HEIGHT, camera=CAMERA)
        busy, waiting = self.next_id(), self.next_id()
        await self.send_in_order(first, busy, camera=orbited(0.7))
        await self.send_in_order(second, waiting, camera=orbited(1.0))
        (exact, _), = await answers_of(second, waiting, 1)
        self.assertEqual(exact["cache"], "miss")
        await answers_of(first, busy, 1)
        self.assertEqual(reprojected_total(self.server), 0)


# Deadline: a cost table read back from --cost-cache-dir after it was made
# slow on purpose: each mask 250 ms at the reference size, linear in pixels,
# so a 640x360 frame is predicted at 4000 ms, medium 2250, low 1000.
DEADLINE_WIDTH, DEADLINE_HEIGHT = 640, 360
DEADLINE_MS = 1500
SAMPLED = ("--balancer", "cost", "--cost-settings", "off", "--sample-views", "1",
           "--sample-repeats", "1")


def slow_down(folder):
    (table,) = pathlib.Path(folder).glob("*.json")
    data = json.loads(table.read_text())
    for worker in data["workers"]:
        for entry in worker["entries"]:
            entry["mean_ms"] = 250.0
        worker["resolution_exponent"] = 1.0
        worker["resolution_law"] = {"pixels": [], "exponents": []}
        worker["drift"] = 1.0
    table.write_text(json.dumps(data))


class Deadline(InOrder, ServerTestCase):
    # --reproject always: every frame kept is a source, the first one too
    # (busy keeps depth only while renders wait, which here means late).
    SERVER_ARGS = None  # started in setUpClass on the slowed table
    SERVER_ENV = STALLED

    @classmethod
    def setUpClass(cls):
        cls._costs = tempfile.TemporaryDirectory(prefix="marion-deadline-costs-")
        args = SAMPLED + CACHED + ("--cost-cache-dir", cls._costs.name, "--reproject", "always")
        MarionServer(args).start().assert_stops_cleanly()  # times the table
        slow_down(cls._costs.name)
        cls.SERVER_ARGS = args + ("--deadline-ms", str(DEADLINE_MS))
        super().setUpClass()
        costs = cls.server.get_json("/api/costs")
        assert costs["sampling"]["from_cache"], "the slowed table was not read back"

    @classmethod
    def tearDownClass(cls):
        super().tearDownClass()
        cls._costs.cleanup()

    async def test_a_render_predicted_late_degrades_then_warps_then_is_refused(self):
        first, second, third = [await self.connect() for _ in range(3)]
        # Idle: only the low preset is predicted within the deadline.
        message, _, _ = await first.frame(self.next_id(), DEADLINE_WIDTH, DEADLINE_HEIGHT,
                                          camera=CAMERA)
        self.assertEqual(message["quality"], "low", message)
        self.assertEqual(message["cache"], "miss")
        # Nearby and idle: low again, warped first (always).
        busy = self.next_id()
        await self.send_in_order(first, busy, DEADLINE_WIDTH, DEADLINE_HEIGHT, camera=orbited(0.6))
        # Behind it even the lowest misses: the cached frame is warped and
        # the exact frame, at the lowest preset, follows.
        late = self.next_id()
        await self.send_in_order(second, late, DEADLINE_WIDTH, DEADLINE_HEIGHT, camera=orbited(1.2))
        # And with nothing cached near its state, it is refused.
        refused = self.next_id()
        await self.send_in_order(third, refused, DEADLINE_WIDTH, DEADLINE_HEIGHT, camera=orbited(1.2),
                               params={"effects.fog": 0.5})
        (error, _), = await answers_of(third, refused, 1)
        self.assertEqual((error["type"], error["code"]), ("error", "overloaded"), error)
        self.assertIn("deadline", error["message"])
        (warped, _), (exact, _) = await answers_of(second, late, 2)
        self.assertEqual(warped["cache"], "reprojected", warped)
        self.assertEqual(warped["quality"], "low")
        self.assertEqual((exact["cache"], exact["quality"]), ("miss", "low"))
        self.assertEqual([(m["cache"], m["quality"]) for m, _ in await answers_of(first, busy, 2)],
                         [("reprojected", "low"), ("miss", "low")])
        metrics = self.server.metrics()[0]
        self.assertGreaterEqual(metrics["marion_deadline_degraded_total"].total(), 3)
        frames = metrics["marion_deadline_frames_total"]
        self.assertEqual(frames.total(), 3)
        if marion_server.TIME_SCALE == 1:
            # A low frame takes a stalled second and a little: within 1.5 s.
            self.assertGreaterEqual(frames.value(outcome="met"), 1)


if __name__ == "__main__":
    marion_server.main()
