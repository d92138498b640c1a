#!/usr/bin/python3
"""Render-scene hot reload in a running marion-server (--watch-scenes): a new
build of the plugin is swapped in on the open WebSocket, which is sent the new
schema and gets frames of the new code, without the data being reloaded; a
corrupt file, a plugin of another ABI and one that throws while it starts
leave the previous build serving, and /api/status says why; the original
build brought back serves again.

    MARION_TEST_PLUGIN_DIR=build/release/tests/plugins MARION_SCENE_DIR=build/release/scenes \\
        /usr/bin/python3 tests/server/test_scene_reload.py --server build/release/server/marion-server
"""
import os
import random
import shutil
import tempfile
import time

import numpy

import marion_server
from marion_server import ServerTestCase

SCENES = os.environ.get("MARION_SCENE_DIR", "")
PLUGINS = os.environ.get("MARION_TEST_PLUGIN_DIR", "")
ORIGINAL = os.path.join(SCENES, "marion-cell-render.so")
DATA = os.path.join(SCENES, "marion-cell-data.so")
VARIANT = os.path.join(PLUGINS, "marion-cell-render-variant.so")
WRONG_ABI = os.path.join(PLUGINS, "marion-test-wrong-abi-scene.so")
THROWING = os.path.join(PLUGINS, "marion-test-throwing-scene.so")
# The variant's default background (scenes/cell-render/src/CellScene.cpp).
LIGHT = [0.86, 0.84, 0.78]


def background_default(schema):
    for parameter in schema["parameters"]:
        if parameter["name"] == "effects.background":
            return parameter["default"]
    raise AssertionError("the schema has no effects.background")


def corner(pixels):
    """The mean colour of the top-left 8x8 pixels: background in every view."""
    return pixels[:8, :8].reshape(-1, 3).mean(axis=0)


class SceneReload(ServerTestCase):
    SERVER_ARGS = None  # set in setUpClass: a render scene file of its own

    @classmethod
    def setUpClass(cls):
        for path in (ORIGINAL, VARIANT, WRONG_ABI, THROWING):
            if not os.path.isfile(path):
                raise RuntimeError(f"{path} is missing: set MARION_SCENE_DIR and "
                                   "MARION_TEST_PLUGIN_DIR to the build's scenes/ and "
                                   "tests/plugins/")
        cls._folder = tempfile.TemporaryDirectory(prefix="marion-scenes-test-")
        cls.plugin = os.path.join(cls._folder.name, "render.so")
        shutil.copyfile(ORIGINAL, cls.plugin)
        # The cost balancer, with a small table, to see it timed again.
        cls.SERVER_ARGS = ("--render-scene", cls.plugin, "--watch-scenes", "0.1",
                           "--balancer", "cost", "--cost-settings", "off", "--sample-views", "1",
                           "--sample-repeats", "1")
        super().setUpClass()

    @classmethod
    def tearDownClass(cls):
        super().tearDownClass()
        cls._folder.cleanup()

    def replace_plugin(self, source=None, data=None):
        """Overwrites the plugin in place, as a linker does; returns when."""
        if data is None:
            with open(source, "rb") as f:
                data = f.read()
        with open(self.plugin, "wb") as out:
            out.write(data)
        return time.monotonic()

    def status(self):
        return self.server.get_json("/api/status")

    async def next_schema(self, client, timeout=60):
        """Reads the connection until the server pushes a schema message."""
        deadline = time.monotonic() + marion_server.scaled(timeout)
        while time.monotonic() < deadline:
            message, _ = await client.recv_message(timeout)
            if message["type"] == "schema":
                return message
        raise AssertionError("no schema message arrived")

    def wait_for_refusal(self, expected, what):
        """Waits until /api/status names `expected` as why the render scene's
        last build was refused; returns the error."""
        self.server.wait_until(
            lambda: expected in (self.status()["scenes"]["render"]["error"] or ""), 60,
            f"{what} to be refused")
        return self.status()["scenes"]["render"]["error"]

    async def test_a_new_build_reaches_the_open_connection_and_a_broken_one_does_not(self):
        client = await self.connect()
        welcome = await client.hello()
        first_build = welcome["scene"]["build"]
        self.assertEqual(welcome["scene"]["name"], "cell")
        self.assertIsNone(welcome["scene"]["timeline"])
        self.assertLess(sum(background_default(welcome["schema"])), 0.5)
        _, before, _ = await client.frame(self.next_id())
        self.assertLess(corner(before).mean(), 80)  # the dark default background
        status = self.status()
        self.assertEqual(status["scenes"]["render"]["build"], first_build)
        self.assertEqual(status["scenes"]["render"]["reloads"], 0)
        self.assertEqual(status["scenes"]["render"]["file"], self.plugin)
        dataset_version = status["dataset"]["version"]
        scene_version = status["scene"]["version"]
        costs = self.server.get_json("/api/costs")
        self.assertEqual(costs["scene_version"], scene_version)
        generation = costs["generation"]

        # A second build that differs visibly: the schema arrives, then the
        # frames of the new code, on the same connection.
        changed = self.replace_plugin(VARIANT)
        schema = await self.next_schema(client)
        self.assertNotEqual(schema["scene"]["build"], first_build)
        self.assertEqual([round(c, 2) for c in background_default(schema["schema"])], LIGHT)
        self.assertEqual(schema["scene"]["timeline"], {"start": 0, "duration": 12})
        _, light, _ = await client.frame(self.next_id())
        marion_server.verbose(f"render scene change to the first new frame: "
                              f"{(time.monotonic() - changed) * 1000:.0f} ms")
        self.assertGreater(corner(light).mean(), 180)
        status = self.status()
        self.assertEqual(status["scenes"]["render"]["reloads"], 1)
        self.assertEqual(status["scenes"]["render"]["build"], schema["scene"]["build"])
        self.assertIsNone(status["scenes"]["render"]["error"])
        self.assertEqual(status["workers"][0]["scene_reloads"], 1)
        # No data were reloaded; the scene version (cost table key) moved on.
        self.assertEqual(status["dataset"]["version"], dataset_version)
        self.assertEqual(status["scenes"]["data"]["reloads"], 0)
        self.assertNotEqual(status["scene"]["version"], scene_version)
        # The balancer times the new code in the background.
        self.server.wait_until(
            lambda: self.server.get_json("/api/costs")["generation"] > generation, 120,
            "the cost table of the new build")
        self.assertEqual(self.server.get_json("/api/costs")["scene_version"],
                         status["scene"]["version"])
        # A new connection is welcomed with the new scene.
        other = await self.connect()
        self.assertEqual((await other.hello())["scene"], schema["scene"])

        # Broken builds: each is refused with its reason, the variant serves on.
        for what, data, expected in (
                ("a corrupt file", random.Random(5).randbytes(65536), "cannot be loaded"),
                ("a plugin of another ABI", None, "scene ABI version"),
                ("a scene that throws while it starts", None, "failed to initialise")):
            with self.subTest(what):
                source = {"a plugin of another ABI": WRONG_ABI,
                          "a scene that throws while it starts": THROWING}.get(what)
                self.replace_plugin(source, data)
                error = self.wait_for_refusal(expected, what)
                self.assertIn(self.plugin, error)
                self.assertEqual(self.status()["scenes"]["render"]["reloads"], 1)
                _, still, _ = await client.frame(self.next_id())
                self.assertGreater(corner(still).mean(), 180)
                self.assertEqual(self.server.http("GET", "/readyz")[0], 200)

        # The original build back: the first frames again, to the pixel.
        self.replace_plugin(ORIGINAL)
        schema = await self.next_schema(client)
        self.assertEqual(schema["scene"]["build"], first_build)
        _, after, _ = await client.frame(self.next_id())
        self.assertLessEqual(numpy.abs(after.astype(int) - before.astype(int)).max(), 2)
        status = self.status()
        self.assertEqual(status["scenes"]["render"]["reloads"], 2)
        self.assertIsNone(status["scenes"]["render"]["error"])
        self.assertEqual(status["dataset"]["version"], dataset_version)


class DataSceneReload(ServerTestCase):
    """A data-scene build that does not load leaves the data serving; a good
    one processes the dataset anew."""

    SERVER_ARGS = None

    @classmethod
    def setUpClass(cls):
        cls._folder = tempfile.TemporaryDirectory(prefix="marion-scenes-test-")
        cls.plugin = os.path.join(cls._folder.name, "data.so")
        shutil.copyfile(DATA, cls.plugin)
        cls.SERVER_ARGS = ("--data-scene", cls.plugin, "--watch-scenes", "0.1")
        super().setUpClass()

    @classmethod
    def tearDownClass(cls):
        super().tearDownClass()
        cls._folder.cleanup()

    def status(self):
        return self.server.get_json("/api/status")

    async def test_a_broken_build_keeps_the_data_and_a_good_one_reprocesses(self):
        client = await self.connect()
        _, before, _ = await client.frame(self.next_id())
        status = self.status()
        self.assertEqual(status["scenes"]["data"]["file"], self.plugin)
        version = status["dataset"]["version"]

        with open(self.plugin, "wb") as out:
            out.write(b"\x7fELF not really")
        self.server.wait_until(
            lambda: "cannot be loaded" in (self.status()["scenes"]["data"]["error"] or ""), 60,
            "the broken data scene to be refused")
        status = self.status()
        self.assertEqual(status["dataset"]["version"], version)
        self.assertEqual(status["scenes"]["data"]["reloads"], 0)
        _, still, _ = await client.frame(self.next_id())
        self.assertEqual(marion_server.pixel_difference(before, still), 0.0)

        # A good build again: the dataset is processed anew (a new version).
        shutil.copyfile(DATA, self.plugin)
        self.server.wait_until(lambda: self.status()["scenes"]["data"]["reloads"] == 1, 120,
                               "the data scene to be swapped in")
        status = self.status()
        self.assertGreater(status["dataset"]["version"], version)
        self.assertIsNone(status["scenes"]["data"]["error"])
        _, after, _ = await client.frame(self.next_id())
        self.assertLess(marion_server.pixel_difference(before, after), 0.01)


if __name__ == "__main__":
    marion_server.main()
