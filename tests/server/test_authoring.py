#!/usr/bin/python3
"""The studio's edits of the presets folder (docs/stories.md, "Authoring"):
GET/PUT/DELETE /api/views/NAME and /api/stories/NAME behind the author token
(MARION_AUTHOR_TOKEN). Every refusal says why: no token, a wrong one, a body
the folder's rules refuse (with the schema's words), a write over a version
the writer did not read (412), a name that tries to leave the folder, a
story naming a missing preset, a preset a story still times, a full disk
(the old file stays whole). Connected clients are told of every change.

    /usr/bin/python3 tests/server/test_authoring.py --server build/release/server/marion-server
"""
import json
import os
import subprocess
import tempfile
import threading
import unittest
import urllib.parse

import marion_server
from marion_server import (NUCLEUS_VIEW as NUCLEUS, OVERVIEW_VIEW as OVERVIEW,
                           TOUR_STORY as TOUR, MarionServer, ServerTestCase, authored)

TOKEN = "studio-token-for-tests"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def write_folder(folder):
    marion_server.write_presets(folder, OVERVIEW, NUCLEUS, TOUR)


def quote(name):
    return urllib.parse.quote(name, safe="")


class Authoring(ServerTestCase):
    SERVER_ARGS = None  # set in setUpClass: a presets folder of its own
    SERVER_ENV = {"MARION_AUTHOR_TOKEN": TOKEN}

    @classmethod
    def setUpClass(cls):
        cls._root = tempfile.TemporaryDirectory(prefix="marion-authoring-test-")
        cls.folder = os.path.join(cls._root.name, "presets")
        os.mkdir(cls.folder)
        write_folder(cls.folder)
        # Not watched: every change clients hear of is the API's own.
        cls.SERVER_ARGS = ("--presets", cls.folder, "--watch-presets", "0")
        super().setUpClass()

    @classmethod
    def tearDownClass(cls):
        super().tearDownClass()
        cls._root.cleanup()

    def call(self, method, path, body=None, headers=None, auth=True):
        """(status, headers, JSON or raw bytes) of one authoring request."""
        return authored(self.server.http, method, path, TOKEN if auth else None, body, headers)

    def assert_refused(self, answer, status, code, words=()):
        got_status, _, body = answer
        self.assertEqual(got_status, status, body)
        self.assertEqual(body["error"], code, body)
        for word in words:
            self.assertIn(word, body["message"])
        return body

    def files(self):
        return sorted(os.listdir(self.folder))

    async def test_token_missing_or_wrong_is_403_with_the_reason(self):
        for path in ("/api/views", "/api/views/overview", "/api/stories/tour"):
            with self.subTest(path=path):
                self.assert_refused(self.call("GET", path, auth=False), 403, "no_token",
                                    ["Authorization: Bearer"])
                self.assert_refused(
                    self.call("GET", path, auth=False,
                              headers={"Authorization": "Bearer not-the-token"}),
                    403, "wrong_token", ["wrong"])
        before = self.files()
        self.assert_refused(self.call("PUT", "/api/views/sneaky", dict(OVERVIEW, name="sneaky"),
                                      auth=False, headers={"If-None-Match": "*"}),
                            403, "no_token")
        self.assert_refused(self.call("DELETE", "/api/views/overview", auth=False,
                                      headers={"If-Match": "*"}), 403, "no_token")
        self.assertEqual(self.files(), before)
        # Other methods are named, with what the path takes.
        status, headers, _ = self.call("POST", "/api/views/overview", {})
        self.assertEqual(status, 405)
        self.assertEqual(headers["allow"], "GET, HEAD, PUT, DELETE")

    async def test_a_preset_is_created_read_updated_and_clients_are_told(self):
        client = await self.connect()
        await client.hello()
        side = {"camera": {"eye": [30, 0, 0], "target": [0, 0, 0]},
                "parameters": {"effects.fog": 0.5}}
        status, headers, body = self.call("PUT", "/api/views/side", side,
                                          headers={"If-None-Match": "*"})
        self.assertEqual(status, 201, body)
        self.assertEqual(body["file"], "side.view.json")
        etag = headers["etag"]
        self.assertEqual(body["etag"], etag)
        self.assertRegex(etag, r'^"[0-9a-f]{32}"$')
        # The connection hears of it, and renders it by name.
        message, _ = await client.recv_message(timeout=30)
        self.assertEqual(message["type"], "views", message)
        self.assertIn("side", [p["name"] for p in message["view_presets"]])
        await client.frame(self.next_id(), view="side")

        # GET answers the file's bytes and the same version.
        status, headers, stored = self.call("GET", "/api/views/side")
        self.assertEqual(status, 200)
        self.assertEqual(headers["etag"], etag)
        self.assertEqual(stored["name"], "side")
        self.assertEqual(stored["parameters"], {"effects.fog": 0.5})
        listed = self.call("GET", "/api/views")[2]["view_presets"]
        self.assertIn({"name": "side", "file": "side.view.json", "etag": etag}, listed)

        # An update names the version it edits and gets the next one.
        status, headers, body = self.call(
            "PUT", "/api/views/side", dict(side, parameters={"effects.fog": 0.25}),
            headers={"If-Match": etag})
        self.assertEqual(status, 200, body)
        self.assertNotEqual(headers["etag"], etag)
        self.assertFalse(body["created"])
        message, _ = await client.recv_message(timeout=30)
        self.assertEqual(message["type"], "views", message)
        side_now = next(p for p in message["view_presets"] if p["name"] == "side")
        self.assertEqual(side_now["parameters"]["effects.fog"], 0.25)
        # No temporary file is left beside it.
        self.assertEqual([f for f in self.files() if "partial" in f], [])

    async def test_a_conflicting_write_is_412_and_loses_nothing(self):
        _, headers, _ = self.call("PUT", "/api/stories/draft",
                                  {"steps": [{"preset": "overview", "hold": 1}]},
                                  headers={"If-None-Match": "*"})
        read_by_both = headers["etag"]
        first = {"steps": [{"preset": "overview", "hold": 2}]}
        second = {"steps": [{"preset": "nucleus", "hold": 3}]}
        status, headers, _ = self.call("PUT", "/api/stories/draft", first,
                                       headers={"If-Match": read_by_both})
        self.assertEqual(status, 200)
        now = headers["etag"]
        body = self.assert_refused(
            self.call("PUT", "/api/stories/draft", second, headers={"If-Match": read_by_both}),
            412, "precondition_failed", ["changed since", "read it again"])
        self.assertEqual(body["etag"], now)
        stored = self.call("GET", "/api/stories/draft")[2]
        self.assertEqual(stored["steps"][0]["hold"], 2)
        # Creating what exists, and overwriting without saying which version.
        self.assert_refused(self.call("PUT", "/api/stories/draft", second,
                                      headers={"If-None-Match": "*"}),
                            412, "precondition_failed", ["already exists"])
        self.assert_refused(self.call("PUT", "/api/stories/draft", second), 428,
                            "precondition_required", ["If-Match"])
        # If-Match: * overwrites whatever is there.
        status, _, _ = self.call("PUT", "/api/stories/draft", second, headers={"If-Match": "*"})
        self.assertEqual(status, 200)
        self.assertEqual(self.call("DELETE", "/api/stories/draft",
                                   headers={"If-Match": "*"})[0], 204)

    async def test_simultaneous_writes_of_one_version_let_exactly_one_through(self):
        _, headers, _ = self.call("PUT", "/api/views/race", dict(OVERVIEW, name="race"),
                                  headers={"If-None-Match": "*"})
        etag = headers["etag"]
        statuses = []

        def edit(fog):
            status, _, _ = self.call("PUT", "/api/views/race",
                                     dict(OVERVIEW, name="race",
                                          parameters={"effects.fog": fog}),
                                     headers={"If-Match": etag})
            statuses.append(status)

        threads = [threading.Thread(target=edit, args=(0.1 * (i + 1),)) for i in range(6)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        self.assertEqual(sorted(statuses), [200] + [412] * 5)
        self.assertEqual(self.call("DELETE", "/api/views/race", headers={"If-Match": "*"})[0], 204)

    async def test_bad_bodies_are_400_with_the_reason(self):
        before = self.files()
        cases = [
            ("/api/views/v", "{", "not valid JSON"),
            ("/api/views/v", "[1, 2]", "JSON object"),
            ("/api/views/v", {"steps": []}, '"camera"'),
            ("/api/stories/s", OVERVIEW, '"steps"'),
            ("/api/views/v", dict(OVERVIEW, name="other"), '"other"'),
            # The schema's words for a parameter it does not know, or out of range.
            ("/api/views/v", dict(OVERVIEW, name="v", parameters={"effects.nonsense": 1}),
             "effects.nonsense"),
            ("/api/views/v", dict(OVERVIEW, name="v", parameters={"effects.fog": 7}),
             "effects.fog"),
            ("/api/views/v", {"camera": {"eye": [1, 1, 1], "target": [1, 1, 1]}}, "eye"),
            # A story naming a preset the folder does not hold.
            ("/api/stories/s", {"steps": [{"preset": "overview"}, {"preset": "nowhere"}]},
             'no preset "nowhere"'),
            ("/api/stories/s", {"steps": [{"preset": "overview", "easing": "bouncy"}]},
             "bouncy"),
        ]
        for path, body, words in cases:
            with self.subTest(path=path, body=body):
                self.assert_refused(self.call("PUT", path, body, headers={"If-None-Match": "*"}),
                                    400, "bad_body", [words])
        # A body over the cap.
        huge = dict(OVERVIEW, name="v", padding="x" * (64 * 1024))
        status, _, _ = self.call("PUT", "/api/views/v", huge, headers={"If-None-Match": "*"})
        self.assertEqual(status, 413)
        self.assertEqual(self.files(), before)

    async def test_names_that_try_to_leave_the_folder_are_rejected(self):
        outside = sorted(os.listdir(self._root.name))
        before = self.files()
        names = ["../escape", "..", "a/b", "a\\b", ".hidden", "x" * 101, "tab\there", ""]
        raw = ["%2e%2e%2fescape", "a%2Fb", "%ff%fe", "nul%00byte", "%zz"]
        paths = [f"/api/views/{quote(n)}" for n in names] + [f"/api/views/{r}" for r in raw]
        for path in paths:
            with self.subTest(path=path):
                self.assert_refused(self.call("PUT", path, OVERVIEW, headers={"If-Match": "*"}),
                                    400, "bad_name")
                self.assert_refused(self.call("GET", path), 400, "bad_name")
        self.assertEqual(self.files(), before)
        self.assertEqual(sorted(os.listdir(self._root.name)), outside)
        # Any other Unicode is a name, up to 100 bytes of UTF-8.
        name = "Zellkern – nah 🔬"
        status, headers, _ = self.call("PUT", f"/api/views/{quote(name)}",
                                       dict(OVERVIEW, name=name),
                                       headers={"If-None-Match": "*"})
        self.assertEqual(status, 201)
        self.assertEqual(self.call("GET", f"/api/views/{quote(name)}")[2]["name"], name)
        self.assertEqual(self.call("DELETE", f"/api/views/{quote(name)}",
                                   headers={"If-Match": headers["etag"]})[0], 204)

    async def test_deleting_needs_a_version_and_no_story_timing_it(self):
        self.assert_refused(self.call("DELETE", "/api/views/nowhere", headers={"If-Match": "*"}),
                            404, "not_found")
        self.assert_refused(self.call("GET", "/api/stories/nowhere"), 404, "not_found")
        _, headers, _ = self.call("PUT", "/api/views/doomed", dict(OVERVIEW, name="doomed"),
                                  headers={"If-None-Match": "*"})
        _, story_headers, _ = self.call("PUT", "/api/stories/uses-doomed",
                                        {"steps": [{"preset": "doomed"}]},
                                        headers={"If-None-Match": "*"})
        self.assert_refused(self.call("DELETE", "/api/views/doomed"), 428,
                            "precondition_required")
        self.assert_refused(self.call("DELETE", "/api/views/doomed",
                                      headers={"If-Match": '"0123456789abcdef0123456789abcdef"'}),
                            412, "precondition_failed")
        self.assert_refused(self.call("DELETE", "/api/views/doomed",
                                      headers={"If-Match": headers["etag"]}),
                            409, "in_use", ['"uses-doomed"'])
        self.assertEqual(self.call("DELETE", "/api/stories/uses-doomed",
                                   headers={"If-Match": story_headers["etag"]})[0], 204)
        self.assertEqual(self.call("DELETE", "/api/views/doomed",
                                   headers={"If-Match": headers["etag"]})[0], 204)
        self.assertNotIn("doomed.view.json", self.files())
        self.assert_refused(self.call("GET", "/api/views/doomed"), 404, "not_found")

    async def test_hand_written_files_are_edited_in_place(self):
        status, headers, body = self.call("GET", "/api/stories/tour")
        self.assertEqual(status, 200)
        self.assertEqual(body, TOUR)
        status, _, answer = self.call("PUT", "/api/stories/tour",
                                      dict(TOUR, steps=TOUR["steps"][:1]),
                                      headers={"If-Match": headers["etag"]})
        self.assertEqual(status, 200, answer)
        self.assertEqual(answer["file"], "tour.json")
        self.assertNotIn("tour.story.json", self.files())
        with open(os.path.join(self.folder, "tour.json")) as stored:
            self.assertEqual(len(json.load(stored)["steps"]), 1)
        status, _, _ = self.call("PUT", "/api/stories/tour", TOUR,
                                 headers={"If-Match": answer["etag"]})
        self.assertEqual(status, 200)


class AuthoringOff(ServerTestCase):
    """Without an author token authoring is off, and says how to turn it on."""
    SERVER_ARGS = ()

    async def test_every_endpoint_says_authoring_is_off(self):
        for method, path in (("GET", "/api/views"), ("PUT", "/api/views/x"),
                             ("DELETE", "/api/stories/x")):
            with self.subTest(method=method, path=path):
                status, _, data = self.server.http(method, path, AUTH, b"{}")
                self.assertEqual(status, 403)
                body = json.loads(data)
                self.assertEqual(body["error"], "authoring_off")
                self.assertIn("MARION_AUTHOR_TOKEN", body["message"])


class AuthoringWithoutFolder(ServerTestCase):
    SERVER_ARGS = ()
    SERVER_ENV = {"MARION_AUTHOR_TOKEN": TOKEN}

    async def test_a_server_without_presets_folder_says_to_give_one(self):
        status, _, data = self.server.http("PUT", "/api/views/x", AUTH, b"{}")
        self.assertEqual(status, 409)
        self.assertIn("--presets", json.loads(data)["message"])


def can_mount_tmpfs():
    probe = subprocess.run(
        ["unshare", "-rm", "sh", "-c", 'mount -t tmpfs -o size=64k probe "$0"', "/tmp"],
        capture_output=True, text=True)
    return probe.returncode == 0, probe.stderr.strip()


class DiskFull(ServerTestCase):
    """The presets folder on a full file system (a tmpfs in a mount namespace
    of the server's own, filled up before it starts)."""
    SERVER_ARGS = None

    @classmethod
    def setUpClass(cls):
        usable, why = can_mount_tmpfs()
        if not usable:
            raise unittest.SkipTest(
                f"no tmpfs in a user and mount namespace here (unshare -rm: {why})")
        cls._root = tempfile.TemporaryDirectory(prefix="marion-disk-full-test-")
        cls._stage = os.path.join(cls._root.name, "stage")
        cls.folder = os.path.join(cls._root.name, "presets")
        os.mkdir(cls._stage)
        os.mkdir(cls.folder)
        write_folder(cls._stage)
        server = MarionServer(("--presets", cls.folder, "--watch-presets", "0"),
                              {"MARION_AUTHOR_TOKEN": TOKEN})
        script = ('mount -t tmpfs -o size=128k marion-full "$1" && cp "$2"/*.json "$1"/ && '
                  '{ dd if=/dev/zero of="$1/filler.bin" bs=1k 2>/dev/null; true; } && '
                  'shift 2 && exec "$@"')
        server.args = ["unshare", "-rm", "sh", "-c", script, "sh", cls.folder,
                       cls._stage] + server.args
        cls.server = server.start()
        cls._owns_server = True

    @classmethod
    def tearDownClass(cls):
        super().tearDownClass()
        cls._root.cleanup()

    async def test_a_write_that_does_not_fit_leaves_the_old_file_whole(self):
        status, headers, data = self.server.http("GET", "/api/stories/tour", AUTH)
        self.assertEqual(status, 200)
        longer = dict(TOUR, steps=TOUR["steps"] * 200)
        status, _, answer = self.server.http(
            "PUT", "/api/stories/tour",
            dict(AUTH, **{"If-Match": headers["etag"], "Content-Type": "application/json"}),
            json.dumps(longer).encode())
        self.assertEqual(status, 507, answer)
        body = json.loads(answer)
        self.assertEqual(body["error"], "no_space")
        self.assertIn("as it was", body["message"])
        status, after_headers, after = self.server.http("GET", "/api/stories/tour", AUTH)
        self.assertEqual(status, 200)
        self.assertEqual(after, data)
        self.assertEqual(after_headers["etag"], headers["etag"])
        # The server serves on: the story still renders.
        client = await self.connect()
        await client.frame(self.next_id(), story="tour", t=1.0)


if __name__ == "__main__":
    marion_server.main()
