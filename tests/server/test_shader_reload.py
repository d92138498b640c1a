#!/usr/bin/python3
"""Shader hot reload in a running marion-server (--watch-shaders): a changed
shader file reaches the next frames while the WebSocket stays open; a shader
that does not compile leaves the previous programs serving and /api/status
names the file and line; fixing it brings the new program in.

    /usr/bin/python3 tests/server/test_shader_reload.py --server build/release/server/marion-server
"""
import os
import shutil
import tempfile
import time

import numpy

import marion_server
from marion_server import ServerTestCase

PROJECT_SHADERS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shaders")
PRESENT = os.path.join("composite", "present.frag")
ORIGINAL_LINE = "    outColour = finish(texelFetch(uColour, ivec2(gl_FragCoord.xy), 0));"
RED_LINE = "    outColour = vec4(1.0, 0.0, 0.0, 1.0);"


class ShaderReload(ServerTestCase):
    SERVER_ARGS = None  # set in setUpClass: a shader folder of its own

    @classmethod
    def setUpClass(cls):
        cls._shaders = tempfile.TemporaryDirectory(prefix="marion-shaders-test-")
        shutil.copytree(PROJECT_SHADERS, cls._shaders.name, dirs_exist_ok=True)
        cls.SERVER_ARGS = ("--shader-dir", cls._shaders.name, "--watch-shaders", "0.1")
        super().setUpClass()

    @classmethod
    def tearDownClass(cls):
        super().tearDownClass()
        cls._shaders.cleanup()

    def write_present(self, text):
        # Written whole and renamed, as an editor saves, so the watcher never
        # reads half a file.
        path = os.path.join(self._shaders.name, PRESENT)
        with open(path + ".tmp", "w") as out:
            out.write(text)
        os.replace(path + ".tmp", path)
        return time.monotonic()

    def worker_status(self):
        return self.server.get_json("/api/status")["workers"][0]

    def assert_red(self, frame):
        # The present pass draws the frame's render area (where the cell can
        # show); the output around it is cleared to the background, so the
        # red shader turns that area red, not the whole frame.
        red = (frame[..., 0] > 240) & (frame[..., 1] < 15) & (frame[..., 2] < 15)
        self.assertGreater(red.mean(), 0.25)
        marion_server.verbose(f"red: {red.mean() * 100:.0f} % of the frame")

    async def test_a_change_reaches_the_next_frames_and_a_broken_shader_does_not(self):
        with open(os.path.join(self._shaders.name, PRESENT)) as source:
            original = source.read()
        self.assertIn(ORIGINAL_LINE, original)
        client = await self.connect()
        _, before, _ = await client.frame(self.next_id())
        self.assertLess(before[..., 0].mean(), 200)  # not a red frame to start with
        reloads = self.worker_status()["shader_reloads"]

        # A visible change: every pixel red.
        changed = self.write_present(original.replace(ORIGINAL_LINE, RED_LINE))
        self.server.wait_until(lambda: self.worker_status()["shader_reloads"] == reloads + 1, 30,
                               "the changed shader to be reloaded")
        _, red, _ = await client.frame(self.next_id())
        marion_server.verbose(f"shader change to the first new frame: "
                              f"{(time.monotonic() - changed) * 1000:.0f} ms")
        self.assert_red(red)
        self.assertIsNone(self.server.get_json("/api/status")["shader_error"])

        # A broken shader: the red program serves on, and the error is shown.
        self.write_present(original.replace(ORIGINAL_LINE, RED_LINE + "\n    this is not glsl;"))
        self.server.wait_until(lambda: self.worker_status()["shader_error"] is not None, 30,
                               "the broken shader to be reported")
        status = self.server.get_json("/api/status")
        self.assertIn("present.frag", status["shader_error"])
        self.assertEqual(status["shader_error"], status["workers"][0]["shader_error"])
        self.assertEqual(self.worker_status()["shader_reloads"], reloads + 1)
        _, still, _ = await client.frame(self.next_id())
        self.assert_red(still)  # the same connection, the old program
        self.assertEqual(self.server.http("GET", "/readyz")[0], 200)

        # Fixed: the original program is back and the error gone.
        self.write_present(original)
        self.server.wait_until(lambda: self.worker_status()["shader_reloads"] == reloads + 2, 30,
                               "the fixed shader to be reloaded")
        self.assertIsNone(self.server.get_json("/api/status")["shader_error"])
        _, after, _ = await client.frame(self.next_id())
        difference = numpy.abs(after.astype(int) - before.astype(int))
        self.assertLessEqual(difference.max(), 2)

    async def test_files_beside_the_shaders_that_are_not_sources_change_nothing(self):
        # What an editor leaves beside a shader while saving (a temporary
        # file before the rename, a swap file, a backup) and a note: not
        # GLSL sources, so neither the scene version nor the programs change.
        # (Before, a poll that fell between write_present's write of the
        # temporary file and its rename counted a reload of its own.)
        before = self.server.get_json("/api/status")
        folder = os.path.join(self._shaders.name, "composite")
        junk = [os.path.join(folder, name) for name in
                ("present.frag.tmp", ".present.frag.swp", "present.frag~")]
        junk.append(os.path.join(self._shaders.name, "NOTES.txt"))
        for path in junk:
            with open(path, "w") as out:
                out.write("this is not glsl;\n")
        time.sleep(1.0)  # ten polls of the watcher
        written = self.server.get_json("/api/status")
        for path in junk:
            os.remove(path)
        time.sleep(1.0)
        removed = self.server.get_json("/api/status")
        for status in (written, removed):
            self.assertEqual(status["scene"]["version"], before["scene"]["version"])
            self.assertEqual(status["workers"][0]["shader_reloads"],
                             before["workers"][0]["shader_reloads"])
            self.assertIsNone(status["shader_error"])


if __name__ == "__main__":
    marion_server.main()
