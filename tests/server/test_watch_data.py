#!/usr/bin/python3
"""Live data in a running marion-server (--watch-data): a layer's file that
changes on disk is re-processed (the unchanged layer read back from the
processed-data cache) and swapped in; the open connection is pushed the new
dataset version, layers and schema, and its next frame of the same state shows
the change and is not answered from the frame cache. A file that no longer
processes leaves the old data serving with the reason in /api/status, until a
good one comes. A stop while a change is being processed is clean.

    MARION_SCENE_DIR=build/release/scenes \\
        /usr/bin/python3 tests/server/test_watch_data.py --server build/release/server/marion-server
"""
import asyncio
import json
import os
import signal
import tempfile
import time

import marion_server
from marion_server import MarionServer, ServerTestCase

WIDTH, HEIGHT = 320, 180
# Straight down onto the z = 0 plane: x to the right, y up; at 40 µm with a
# 40° field of view the frame is 29 µm high, 52 µm wide (6.15 px per µm).
CAMERA = {"eye": [0, 0, 40], "target": [0, 0, 0], "up": [0, 1, 0], "fov_deg": 40}
PX_PER_UM = HEIGHT / (2 * 40 * 0.36397)  # tan(20°)


def pixel_of(x_um, y_um):
    """(row, column) of a point of the z = 0 plane in the frame."""
    return (round(HEIGHT / 2 - y_um * PX_PER_UM), round(WIDTH / 2 + x_um * PX_PER_UM))


def write_octahedron(path, centre_x, radius=6):
    """An octahedron centred on (centre_x, 0, 0): the membrane layer. The
    comment line makes the size differ between versions, whatever the file
    system's time resolution."""
    with open(path, "w") as obj:
        obj.write(f"# octahedron at x = {centre_x}\n")
        for v in ((radius, 0, 0), (-radius, 0, 0), (0, radius, 0), (0, -radius, 0),
                  (0, 0, radius), (0, 0, -radius)):
            obj.write("v %g %g %g\n" % (v[0] + centre_x, v[1], v[2]))
        for f in ((1, 3, 5), (3, 2, 5), (2, 4, 5), (4, 1, 5),
                  (3, 1, 6), (2, 3, 6), (4, 2, 6), (1, 4, 6)):
            obj.write("f %d %d %d\n" % f)


def write_fibres(path, fibres):
    """A text fibre file: `x y z` per line, a blank line between fibres."""
    with open(path, "w") as text:
        text.write("\n\n".join("\n".join("%g %g %g" % p for p in fibre) for fibre in fibres))
        text.write("\n")


# Two centre-lines along the bottom of the frame, away from the membrane.
TUBES = [[(-12, -11, 0), (12, -11, 0)], [(-12, -12.5, 0), (0, -12.5, 1), (12, -12.5, 0)]]


def write_cell(folder, membrane_x=0.0):
    write_octahedron(os.path.join(folder, "cell.obj"), membrane_x)
    write_fibres(os.path.join(folder, "tubes.txt"), TUBES)
    manifest = os.path.join(folder, "cell.json")
    with open(manifest, "w") as file:
        json.dump({"name": "watched-cell", "layers": [
            {"name": "membrane", "kind": "surface", "source": {"mesh": "cell.obj"}},
            {"name": "tubes", "kind": "fibres", "source": {"fibres": "tubes.txt"}}]}, file)
    return manifest


def patch(pixels, row, column, half=4):
    return pixels[row - half:row + half, column - half:column + half].astype(float)


def patch_change(a, b, row, column):
    """Mean absolute difference of two frames around (row, column), 0..255."""
    return float(abs(patch(a, row, column) - patch(b, row, column)).mean())


class WatchData(ServerTestCase):
    SERVER_ARGS = None  # set in setUpClass: a cell of its own

    @classmethod
    def setUpClass(cls):
        cls._folder = tempfile.TemporaryDirectory(prefix="marion-watch-data-test-")
        cls.folder = cls._folder.name
        cls.cache = os.path.join(cls.folder, "cache")
        cls.manifest = write_cell(cls.folder)
        cls.SERVER_ARGS = ("--manifest", cls.manifest, "--watch-data", "0.2",
                           "--cache-dir", cls.cache, "--frame-cache-mb", "64")
        super().setUpClass()

    @classmethod
    def tearDownClass(cls):
        super().tearDownClass()
        cls._folder.cleanup()

    def status(self):
        return self.server.get_json("/api/status")

    def cache_entries(self):
        return sorted(name for name in os.listdir(self.cache) if name.endswith(".mcache"))

    async def next_schema(self, client, timeout=60):
        """The schema message the server pushes next (or pushed during a render)."""
        kept = client.take_pushed("schema")
        if kept is not None:
            return kept
        deadline = time.monotonic() + marion_server.scaled(timeout)
        while time.monotonic() < deadline:
            message, _ = await client.recv_message(timeout)
            if message["type"] == "schema":
                return message
        raise AssertionError("no schema message arrived" + self.server.output())

    async def view(self, client):
        """The same render state every time: (frame message, pixels)."""
        message, pixels, _ = await client.frame(self.next_id(), WIDTH, HEIGHT, camera=CAMERA)
        return message, pixels

    async def test_a_changed_file_reaches_the_open_connection_and_a_broken_one_does_not(self):
        client = await self.connect()
        welcome = await client.hello()
        self.assertEqual(welcome["dataset"], {"name": "watched-cell", "version": 1})
        self.assertEqual([layer["name"] for layer in welcome["layers"]], ["membrane", "tubes"])
        status = self.status()
        self.assertEqual(status["dataset"]["version"], 1)
        self.assertIsNone(status["dataset"]["error"])
        self.assertEqual(status["dataset"]["watch"]["seconds"], 0.2)
        self.assertEqual(status["dataset"]["watch"]["updates"], 0)
        generation = status["frame_cache"]["generation"]
        entries = self.cache_entries()
        self.assertEqual(len(entries), 2, f"one cache entry per layer: {entries}")

        first, before = await self.view(client)
        self.assertEqual(first["cache"], "miss")
        again, same = await self.view(client)
        self.assertEqual(again["cache"], "hit", "the same state is answered from the cache")

        # Where the membrane was and where it goes: 9 µm to the right.
        left, right = pixel_of(-4, 0), pixel_of(13, 0)
        corner = (10, 10)  # background in both

        changed = time.monotonic()
        write_octahedron(os.path.join(self.folder, "cell.obj"), 9.0)
        schema = await self.next_schema(client)
        pushed = time.monotonic()
        self.assertEqual(schema["dataset"], {"name": "watched-cell", "version": 2})
        self.assertEqual(schema["layers"], welcome["layers"])
        self.assertEqual(schema["scene"], welcome["scene"])
        self.assertEqual(schema["schema"], welcome["schema"])

        # The schema is pushed while the watcher installs the version, so
        # its counter may follow the message by a moment.
        self.server.wait_until(lambda: self.status()["dataset"]["watch"]["updates"] == 1, 30,
                               "the watcher to count the update")
        status = self.status()
        self.assertEqual(status["dataset"]["version"], 2)
        self.assertIsNone(status["dataset"]["error"])
        self.assertGreater(status["frame_cache"]["generation"], generation,
                           "the frame cache dropped the old data's frames")
        self.assertEqual((await client.hello())["dataset"]["version"], 2)
        new_entries = self.cache_entries()
        self.assertEqual(len(new_entries), 3,
                         f"only the changed layer was processed again: {entries} -> {new_entries}")
        self.assertTrue(set(entries) < set(new_entries))

        after_message, after = await self.view(client)
        shown = time.monotonic()
        marion_server.verbose(
            f"file change to pushed schema {(pushed - changed) * 1000:.0f} ms, to the new "
            f"frame {(shown - changed) * 1000:.0f} ms; processing (through the cache) "
            f"{status['dataset']['watch']['process_ms']:.1f} ms")
        self.assertEqual(after_message["cache"], "miss", "no frame of the old data is served")
        self.assertGreater(patch_change(before, after, *left), 8, "the membrane left x = -4")
        self.assertGreater(patch_change(before, after, *right), 8, "and came to x = 13")
        self.assertLess(patch_change(before, after, *corner), 2, "the background stays")
        self.assertLess(patch_change(before, same, *left), 1, "the hit was the same frame")

        # A file that does not process: the old data serve on, the reason is
        # in /api/status, naming the layer and the file.
        with open(os.path.join(self.folder, "tubes.txt"), "w") as broken:
            broken.write("0 0 0\ninf 0 0 this is not a fibre file at all\n")
        self.server.wait_until(lambda: self.status()["dataset"]["error"] is not None, 60,
                               "the broken fibre file to be refused")
        status = self.status()
        error = status["dataset"]["error"]
        self.assertIn("tubes", error)
        self.assertIn("tubes.txt", error)
        self.assertEqual(status["dataset"]["version"], 2)
        self.assertEqual(status["dataset"]["watch"]["failures"], 1)
        self.assertEqual((await client.hello())["dataset"]["version"], 2)
        _, kept = await self.view(client)
        self.assertLess(patch_change(after, kept, *right), 1, "the old data serve on")

        # A good file again: served, and the error is gone.
        write_fibres(os.path.join(self.folder, "tubes.txt"), TUBES[:1])
        schema = await self.next_schema(client)
        self.assertEqual(schema["dataset"]["version"], 3)
        self.server.wait_until(lambda: self.status()["dataset"]["watch"]["updates"] == 2, 30,
                               "the watcher to count the second update")
        status = self.status()
        self.assertIsNone(status["dataset"]["error"])
        self.assertEqual(status["dataset"]["version"], 3)
        fixed_message, _ = await self.view(client)
        self.assertEqual(fixed_message["cache"], "miss")


class StopWhileProcessing(ServerTestCase):
    """SIGTERM while a change is being processed: the server waits for it
    and exits 0."""

    SERVER_ARGS = None

    @classmethod
    def setUpClass(cls):
        cls._folder = tempfile.TemporaryDirectory(prefix="marion-watch-data-stop-")
        cls.folder = cls._folder.name
        cls.manifest = write_cell(cls.folder)
        cls.SERVER_ARGS = ("--manifest", cls.manifest, "--watch-data", "0.1", "--no-cache")
        super().setUpClass()

    @classmethod
    def tearDownClass(cls):
        cls.server = None  # stopped by the test
        super().tearDownClass()
        cls._folder.cleanup()

    def test_a_stop_while_processing_is_clean(self):
        # Many long centre-lines, up-sampled and smoothed: a processing long
        # enough to be caught under way (a stop after it is checked too).
        fibres = [[(-12 + 0.5 * i, y * 0.02, 0) for i in range(49)] for y in range(600)]
        write_fibres(os.path.join(self.folder, "tubes.txt"), fibres)
        seen = {}

        def picked_up():
            status = self.server.get_json("/api/status")
            seen.update(reloading=status["reloading"], version=status["dataset"]["version"])
            return status["reloading"] or status["dataset"]["version"] > 1

        self.server.wait_until(picked_up, 60, "the change to be picked up")
        marion_server.verbose(f"stopped with {seen}")
        code = self.server.stop()  # SIGTERM, then the exit code
        self.assertEqual(code, 0, self.server.output())

if __name__ == "__main__":
    marion_server.main()
