#!/usr/bin/python3
"""Render jobs (docs/stories.md, "Rendering a story to video on the server"): POST
/api/render-jobs renders a story of the presets folder to an MP4 on the
server's workers in the background; GET says its state and progress, the
video is served once done and has the story's frame count and duration
(ffprobe); DELETE cancels; a job for a missing story, a bad body or no author
token is refused with the reason; a job waits while interactive renders come
in, and a shader reload mid-job goes on with the new code and says so.

    /usr/bin/python3 tests/server/test_render_jobs.py --server build/release/server/marion-server
"""
import asyncio
import json
import os
import shutil
import subprocess
import tempfile
import time
import unittest

import marion_server
from marion_server import NUCLEUS_VIEW, OVERVIEW_VIEW, ServerTestCase, authored

TOKEN = "render-jobs-test-token"

# 1.2 s: at 10 fps, 13 frames.
SHORT = {"name": "short", "steps": [{"preset": "overview", "hold": 0.2},
                                    {"preset": "nucleus", "transition": 1.0, "hold": 0.0}]}
# Long enough to be cancelled while it runs.
LONG = {"name": "long", "steps": [{"preset": "overview", "hold": 30},
                                  {"preset": "nucleus", "transition": 30, "hold": 0}]}
# Over the 36000 frames a job may have, at 120 fps.
HUGE = {"name": "huge", "steps": [{"preset": "overview", "hold": 400}]}


@unittest.skipIf(shutil.which("ffmpeg") is None or shutil.which("ffprobe") is None,
                 "ffmpeg and ffprobe are needed (deploy/install-deps.sh installs them)")
class RenderJobs(ServerTestCase):
    SERVER_ARGS = None
    SERVER_ENV = {"MARION_AUTHOR_TOKEN": TOKEN}

    @classmethod
    def setUpClass(cls):
        cls._folder = tempfile.TemporaryDirectory(prefix="marion-jobs-presets-")
        marion_server.write_presets(cls._folder.name, OVERVIEW_VIEW, NUCLEUS_VIEW,
                                    SHORT, LONG, HUGE)
        cls.SERVER_ARGS = ("--presets", cls._folder.name, "--frame-cache-mb", "0")
        super().setUpClass()

    @classmethod
    def tearDownClass(cls):
        super().tearDownClass()
        cls._folder.cleanup()

    def call(self, method, path, body=None, auth=True):
        return authored(self.server.http, method, path, TOKEN if auth else None, body)

    def wait_for(self, job, states, timeout=120):
        deadline = time.monotonic() + marion_server.scaled(timeout)
        seen = []
        while True:
            status, _, state = self.call("GET", f"/api/render-jobs/{job}")
            self.assertEqual(status, 200, state)
            seen.append(state)
            if state["state"] in states:
                return state, seen
            if time.monotonic() > deadline:
                self.fail(f"job {job} is still {state['state']}: {state}")
            time.sleep(0.1)

    async def test_a_story_becomes_an_mp4_of_its_frames(self):
        status, _, job = self.call("POST", "/api/render-jobs",
                                   {"story": "short", "width": 160, "height": 90, "fps": 10})
        self.assertEqual(status, 202, job)
        self.assertRegex(job["id"], r"^[0-9a-f]{16}$")
        self.assertIn(job["state"], ("queued", "running"))
        self.assertEqual(job["frames"], 13)
        done, seen = self.wait_for(job["id"], ("done", "failed"))
        self.assertEqual(done["state"], "done", done)
        progress = [s["progress"] for s in seen]
        self.assertEqual(progress, sorted(progress), "progress went back")
        self.assertEqual(progress[-1], 1.0)
        self.assertTrue(all(0.0 <= p <= 1.0 for p in progress))
        self.assertEqual(done["frames_done"], 13)
        self.assertGreater(done["render_fps"], 0)
        self.assertEqual(len(done["scenes"]), 1)
        self.assertIsNone(done["note"])
        self.assertIsNotNone(done["expires_in_s"])
        listed = self.call("GET", "/api/render-jobs")[2]["jobs"]
        self.assertIn(job["id"], [j["id"] for j in listed])

        status, headers, video = self.call("GET", f"/api/render-jobs/{job['id']}/video")
        self.assertEqual(status, 200)
        self.assertEqual(headers["content-type"], "video/mp4")
        self.assertIn("short.mp4", headers["content-disposition"])
        self.assertEqual(len(video), done["video_bytes"])
        status, headers, empty = self.call("HEAD", f"/api/render-jobs/{job['id']}/video")
        self.assertEqual((status, empty), (200, b""))
        self.assertEqual(int(headers["content-length"]), done["video_bytes"])
        with tempfile.NamedTemporaryFile(suffix=".mp4") as out:
            out.write(video)
            out.flush()
            probe = json.loads(subprocess.run(
                ["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
                 "-show_entries", "stream=width,height,nb_read_frames,avg_frame_rate:"
                 "format=duration", "-of", "json", out.name],
                capture_output=True, text=True, check=True).stdout)
        stream = probe["streams"][0]
        self.assertEqual((stream["width"], stream["height"]), (160, 90))
        self.assertEqual(int(stream["nb_read_frames"]), 13)
        self.assertEqual(stream["avg_frame_rate"], "10/1")
        self.assertAlmostEqual(float(probe["format"]["duration"]), 1.3, delta=0.051)

        # Deleting a finished job deletes its video.
        self.assertEqual(self.call("DELETE", f"/api/render-jobs/{job['id']}")[0], 204)
        self.assertEqual(self.call("GET", f"/api/render-jobs/{job['id']}")[0], 404)
        self.assertEqual(self.call("GET", f"/api/render-jobs/{job['id']}/video")[0], 404)

    async def test_a_running_job_is_cancelled(self):
        status, _, job = self.call("POST", "/api/render-jobs",
                                   {"story": "long", "width": 160, "height": 90, "fps": 30})
        self.assertEqual(status, 202, job)
        self.wait_for(job["id"], ("running",))
        self.assertEqual(self.call("GET", f"/api/render-jobs/{job['id']}/video")[0], 409)
        status, _, cancelled = self.call("DELETE", f"/api/render-jobs/{job['id']}")
        self.assertEqual(status, 200, cancelled)
        failed, _ = self.wait_for(job["id"], ("failed",), timeout=30)
        self.assertEqual(failed["error"], "cancelled")
        self.assertLess(failed["frames_done"], failed["frames"])
        # The server renders on.
        client = await self.connect()
        await client.frame(self.next_id())
        self.assertEqual(self.call("DELETE", f"/api/render-jobs/{job['id']}")[0], 204)

    async def test_bad_jobs_are_refused_with_the_reason(self):
        cases = [
            ({"story": "nowhere", "width": 160, "height": 90, "fps": 10}, 404, "unknown_story"),
            ({"width": 160, "height": 90, "fps": 10}, 400, "bad_body"),
            ({"story": "short", "width": 0, "height": 90, "fps": 10}, 400, "bad_body"),
            ({"story": "short", "width": 160.5, "height": 90, "fps": 10}, 400, "bad_body"),
            ({"story": "short", "width": 160, "height": 90, "fps": 0}, 400, "bad_body"),
            ({"story": "short", "width": 160, "height": 90, "fps": "10"}, 400, "bad_body"),
            ({"story": "huge", "width": 160, "height": 90, "fps": 120}, 400, "too_long"),
            (b"{", 400, "bad_body"),
        ]
        for body, status, code in cases:
            with self.subTest(body=body):
                got, _, answer = self.call("POST", "/api/render-jobs", body)
                self.assertEqual(got, status, answer)
                self.assertEqual(answer["error"], code, answer)
        for method, path in (("GET", "/api/render-jobs"), ("POST", "/api/render-jobs"),
                             ("GET", "/api/render-jobs/0123456789abcdef")):
            with self.subTest(method=method, path=path):
                status, _, answer = self.call(method, path, {"story": "short"}, auth=False)
                self.assertEqual(status, 403)
                self.assertEqual(answer["error"], "no_token")
        self.assertEqual(self.call("GET", "/api/render-jobs/0123456789abcdef")[0], 404)
        status, headers, _ = self.call("PUT", "/api/render-jobs", {})
        self.assertEqual(status, 405)
        self.assertEqual(headers["allow"], "GET, HEAD, POST")


PROJECT_SHADERS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shaders")
PRESENT = os.path.join("composite", "present.frag")


@unittest.skipIf(shutil.which("ffmpeg") is None, "ffmpeg is needed")
class RenderJobAcrossAReload(ServerTestCase):
    """A shader folder of its own, watched: a reload while a job waits."""
    SERVER_ARGS = None
    SERVER_ENV = {"MARION_AUTHOR_TOKEN": TOKEN}

    @classmethod
    def setUpClass(cls):
        cls._root = tempfile.TemporaryDirectory(prefix="marion-jobs-reload-")
        cls.presets = os.path.join(cls._root.name, "presets")
        cls.shaders = os.path.join(cls._root.name, "shaders")
        os.mkdir(cls.presets)
        shutil.copytree(PROJECT_SHADERS, cls.shaders)
        marion_server.write_presets(cls.presets, OVERVIEW_VIEW, NUCLEUS_VIEW, LONG)
        cls.SERVER_ARGS = ("--presets", cls.presets, "--shader-dir", cls.shaders,
                           "--watch-shaders", "0.1", "--frame-cache-mb", "0")
        super().setUpClass()

    @classmethod
    def tearDownClass(cls):
        super().tearDownClass()
        cls._root.cleanup()

    def call(self, method, path, body=None):
        return authored(self.server.http, method, path, TOKEN, body)

    def job(self, id):
        status, _, state = self.call("GET", f"/api/render-jobs/{id}")
        self.assertEqual(status, 200, state)
        return state

    async def test_interactive_renders_hold_the_job_and_a_reload_goes_on_with_new_code(self):
        status, _, answer = self.call("POST", "/api/render-jobs",
                                      {"story": "long", "width": 160, "height": 90, "fps": 30})
        self.assertEqual(status, 202, answer)
        job = answer["id"]
        self.eventually(lambda: self.assertGreaterEqual(self.job(job)["frames_done"], 3),
                        timeout=60)
        # A viewer renders back to back: the job takes no frame meanwhile.
        client = await self.connect()
        stop = asyncio.Event()

        async def keep_rendering():
            while not stop.is_set():
                await client.frame(self.next_id())

        viewer = asyncio.create_task(keep_rendering())
        try:
            await asyncio.sleep(marion_server.scaled(0.5))
            held = self.job(job)["frames_done"]
            await asyncio.sleep(marion_server.scaled(1.0))
            self.assertEqual(self.job(job)["frames_done"], held,
                             "the job took frames while a viewer rendered")
            # The shaders change meanwhile (content, not only the stamp).
            reloads = self.server.get_json("/api/status")["workers"][0]["shader_reloads"]
            path = os.path.join(self.shaders, PRESENT)
            with open(path) as source:
                text = source.read()
            with open(path + ".tmp", "w") as out:
                out.write(text + "\n// edited while a render job waits\n")
            os.replace(path + ".tmp", path)
            self.eventually(lambda: self.assertGreater(
                self.server.get_json("/api/status")["workers"][0]["shader_reloads"], reloads),
                timeout=30)
        finally:
            stop.set()
            await viewer
        # Left alone again, it goes on with the new build and says from where.
        self.eventually(lambda: self.assertGreater(self.job(job)["frames_done"], held + 2),
                        timeout=60)
        state = self.job(job)
        self.assertEqual(state["state"], "running", state)
        self.assertEqual(len(state["scenes"]), 2, state)
        # The frame in flight when the viewer came may have been answered after.
        self.assertIn(state["scenes"][1]["from_frame"], (held, held + 1), state)
        self.assertNotEqual(state["scenes"][0]["version"], state["scenes"][1]["version"])
        self.assertIn("reloaded", state["note"])
        self.assertEqual(self.call("DELETE", f"/api/render-jobs/{job}")[0], 200)


if __name__ == "__main__":
    marion_server.main()
