#!/usr/bin/python3
"""View presets and stories served by marion-server (--presets): the welcome
lists them; a render names a preset, or a story and a time, and gets exactly
the frame of that camera and those parameters; bad names and times are clear
errors; the folder is hot-reloaded (open connections are told, a broken file
keeps its last good version serving and /api/status says why).

    /usr/bin/python3 tests/server/test_views.py --server build/release/server/marion-server
"""
import os
import tempfile
import time

import marion_server
from marion_server import OVERVIEW_VIEW as OVERVIEW, TOUR_STORY as TOUR, ServerTestCase
from marion_server import write_preset as write

# On white, so that the interpolated background tells where the story is.
NUCLEUS = dict(marion_server.NUCLEUS_VIEW,
               parameters=dict(marion_server.NUCLEUS_VIEW["parameters"],
                               **{"effects.background": "#ffffff"}))


class Views(ServerTestCase):
    SERVER_ARGS = None  # set in setUpClass: a presets folder of its own

    @classmethod
    def setUpClass(cls):
        cls._folder = tempfile.TemporaryDirectory(prefix="marion-presets-test-")
        for name, content in (("overview.json", OVERVIEW), ("nucleus.json", NUCLEUS),
                              ("tour.json", TOUR)):
            write(cls._folder.name, name, content)
        # No frame cache: equal states must be rendered, not looked up, for the
        # comparisons below to mean anything.
        cls.SERVER_ARGS = ("--presets", cls._folder.name, "--watch-presets", "0.1",
                           "--frame-cache-mb", "0")
        super().setUpClass()

    @classmethod
    def tearDownClass(cls):
        super().tearDownClass()
        cls._folder.cleanup()

    async def test_the_welcome_lists_the_presets_and_stories(self):
        client = await self.connect()
        welcome = await client.hello()
        names = sorted(p["name"] for p in welcome["view_presets"])
        self.assertEqual(names, ["nucleus", "overview"])
        nucleus = next(p for p in welcome["view_presets"] if p["name"] == "nucleus")
        self.assertEqual(nucleus["camera"]["eye"], [22, 0, 6])
        self.assertIs(nucleus["parameters"]["membrane.visible"], False)
        self.assertEqual(nucleus["parameters"]["effects.background"], [1, 1, 1])
        (tour,) = welcome["stories"]
        self.assertEqual(tour["name"], "tour")
        self.assertAlmostEqual(tour["duration"], 4.0)
        self.assertEqual([s["preset"] for s in tour["steps"]], ["overview", "nucleus"])
        self.assertEqual(tour["steps"][1]["easing"], "linear")

    async def test_a_preset_renders_its_camera_and_parameters(self):
        client = await self.connect()
        _, by_name, _ = await client.frame(self.next_id(), view="nucleus")
        _, explicit, _ = await client.frame(
            self.next_id(), camera=NUCLEUS["camera"], params=NUCLEUS["parameters"])
        self.assertEqual(marion_server.pixel_difference(by_name, explicit, tolerance=0), 0)
        _, default, _ = await client.frame(self.next_id())
        self.assertGreater(marion_server.pixel_difference(by_name, default), 0.05)
        # The render's own params go on top of the preset's.
        _, dark, _ = await client.frame(self.next_id(), view="nucleus",
                                        params={"effects.background": "#000000"})
        self.assertLess(dark[0, 0].mean(), 30)
        self.assertGreater(by_name[0, 0].mean(), 225)

    async def test_a_story_frame_is_the_state_at_its_time(self):
        client = await self.connect()
        # The story's camera is rebuilt from its orientation, distance and
        # target, so an edge may move by float rounding: the same picture,
        # not the same bits.
        _, start, _ = await client.frame(self.next_id(), story="tour", t=0.0)
        _, overview, _ = await client.frame(self.next_id(), view="overview")
        self.assertLess(marion_server.pixel_difference(start, overview), 0.003)
        _, end, _ = await client.frame(self.next_id(), story="tour", t=4.0)
        _, nucleus, _ = await client.frame(self.next_id(), view="nucleus")
        self.assertLess(marion_server.pixel_difference(end, nucleus), 0.003)
        # Half-way through the transition: neither end.
        _, middle, _ = await client.frame(self.next_id(), story="tour", t=2.0)
        self.assertGreater(marion_server.pixel_difference(middle, overview), 0.02)
        self.assertGreater(marion_server.pixel_difference(middle, nucleus), 0.02)
        # The same t twice: the same pixels.
        _, again, _ = await client.frame(self.next_id(), story="tour", t=2.0)
        self.assertEqual(marion_server.pixel_difference(middle, again, tolerance=0), 0)

    async def test_a_draft_story_renders_as_the_saved_one_would(self):
        # The studio scrubs an unsaved story: the same engine, the same frame.
        client = await self.connect()
        draft = {"steps": TOUR["steps"]}
        for t in (0.0, 2.0, 3.5):
            _, saved, _ = await client.frame(self.next_id(), story="tour", t=t)
            _, drafted, _ = await client.frame(self.next_id(), story=draft, t=t)
            self.assertEqual(marion_server.pixel_difference(saved, drafted, tolerance=0), 0, t)
        cases = [
            ({"steps": [{"preset": "overview"}, {"preset": "nowhere"}]}, 0, "unknown_view",
             'no preset "nowhere"'),
            ({"steps": [{"preset": "overview", "easing": "bouncy"}]}, 0, "out_of_range",
             "bouncy"),
            ({"steps": []}, 0, "out_of_range", "step"),
            (draft, 9.0, "out_of_range", "0..4"),
        ]
        for story, t, code, words in cases:
            with self.subTest(story=story, t=t):
                message, _ = await client.render(self.next_id(), story=story, t=t)
                self.assertEqual(message["type"], "error", message)
                self.assertEqual(message["code"], code, message)
                self.assertIn(words, message["message"])

    async def test_bad_names_and_times_are_clear_errors(self):
        client = await self.connect()
        cases = [
            ({"view": "nope"}, "unknown_view", "nucleus"),
            ({"story": "nope", "t": 0}, "unknown_view", "tour"),
            ({"story": "tour", "t": 4.5}, "out_of_range", "0..4"),
            ({"story": "tour", "t": -1}, "out_of_range", "0..4"),
            ({"story": "tour"}, "missing_field", "render.t"),
            ({"t": 1.0}, "missing_field", "render.story"),
            ({"view": "nucleus", "story": "tour", "t": 1}, "out_of_range", "exclude"),
            ({"view": 3}, "bad_type", "render.view"),
            ({"view": ""}, "bad_type", "render.view"),
        ]
        for fields, code, words in cases:
            with self.subTest(fields=fields):
                id = self.next_id()
                message, _ = await client.render(id, **fields)
                self.assertEqual(message["type"], "error", message)
                self.assertEqual(message["code"], code, message)
                self.assertIn(words, message["message"])
        await client.frame(self.next_id(), view="overview")  # still open and rendering

    async def test_the_folder_is_hot_reloaded(self):
        client = await self.connect()
        await client.hello()
        folder = self._folder.name
        side = {"name": "side", "camera": {"eye": [30, 0, 0], "target": [0, 0, 0]},
                "parameters": {"effects.fog": 0.5}}
        written = time.monotonic()
        write(folder, "side.json", side)
        message, _ = await client.recv_message(timeout=30)
        self.assertEqual(message["type"], "views", message)
        marion_server.verbose(f"preset written to views message: "
                              f"{(time.monotonic() - written) * 1000:.0f} ms")
        self.assertIn("side", [p["name"] for p in message["view_presets"]])
        await client.frame(self.next_id(), view="side")

        # A broken file: its last good version serves on, and the status says why.
        write(folder, "side.json", '{"name": "side", "camera": ')
        message, _ = await client.recv_message(timeout=30)
        self.assertEqual(message["type"], "views", message)
        self.assertIn("side", [p["name"] for p in message["view_presets"]])
        views = self.server.get_json("/api/status")["views"]
        self.assertEqual(views["folder"], folder)
        (error,) = views["errors"]
        self.assertEqual(error["file"], "side.json")
        self.assertIn("not valid JSON", error["error"])
        self.assertIn("last good version", error["error"])
        await client.frame(self.next_id(), view="side")

        # A parameter the schema does not know: refused with the file's name.
        write(folder, "side.json", dict(side, parameters={"effects.nonsense": 1}))
        message, _ = await client.recv_message(timeout=30)
        (error,) = self.server.get_json("/api/status")["views"]["errors"]
        self.assertIn("effects.nonsense", error["error"])

        os.remove(os.path.join(folder, "side.json"))
        message, _ = await client.recv_message(timeout=30)
        self.assertNotIn("side", [p["name"] for p in message["view_presets"]])
        self.assertEqual(self.server.get_json("/api/status")["views"]["errors"], [])
        message, _ = await client.render(self.next_id(), view="side")
        self.assertEqual(message["code"], "unknown_view")


class NoPresetsFolder(ServerTestCase):
    SERVER_ARGS = ()

    async def test_names_are_refused_and_the_welcome_lists_none(self):
        client = await self.connect()
        welcome = await client.hello()
        self.assertEqual(welcome["view_presets"], [])
        self.assertEqual(welcome["stories"], [])
        message, _ = await client.render(self.next_id(), view="overview")
        self.assertEqual(message["code"], "unknown_view")
        self.assertIn("--presets", message["message"])


if __name__ == "__main__":
    marion_server.main()
