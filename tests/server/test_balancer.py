#!/usr/bin/python3
"""The cost balancer inside the server (--balancer cost): the start-up cost
table has an entry for every visibility mask and a cost for every value of
the settings the schema says change frame time, /readyz waits for it,
frames refine it, a restart with the same devices, data and scene reads it
back instead of sampling again, and a reload samples anew.

    /usr/bin/python3 tests/server/test_balancer.py --server build/release/server/marion-server
"""
import shutil
import tempfile

import marion_server
from marion_server import MarionServer, ServerTestCase


def sampled_args(cache):
    # The data come from the usual processed-data cache; only the cost
    # table gets a folder of its own.
    return ("--balancer", "cost", "--sample-views", "1", "--sample-repeats", "1",
            "--cost-cache-dir", cache)


TOKEN = "marion-balancer-test-token"


class CostBalancer(ServerTestCase):
    SERVER_ARGS = None  # started in setUpClass with a cache folder of its own
    SERVER_ENV = {"MARION_OPERATOR_TOKEN": TOKEN}

    @classmethod
    def setUpClass(cls):
        cls._cache = tempfile.TemporaryDirectory(prefix="marion-costs-test-")
        cls.SERVER_ARGS = sampled_args(cls._cache.name)
        super().setUpClass()
        # Ready once the masks are timed and saved: a copy of the folder now
        # is what a restart before the settings are timed finds.
        cls._partial = tempfile.TemporaryDirectory(prefix="marion-costs-partial-")
        shutil.copytree(cls._cache.name, cls._partial.name, dirs_exist_ok=True)
        # Ready once the masks are timed; the settings follow while serving.
        cls.server.wait_until(
            lambda: not cls.server.get_json("/api/costs")["sampling"]["settings_pending"],
            120, "the cost settings to be timed")

    @classmethod
    def tearDownClass(cls):
        super().tearDownClass()
        cls._cache.cleanup()
        cls._partial.cleanup()

    async def test_the_table_has_every_visibility_mask(self):
        # "sampling" describes the latest build, which may still be timing
        # its settings (after the reload test, say) while the table it will
        # replace serves: once none is pending, it describes this table.
        # (Under TSan in CI it read setting_renders 0 of a build in progress.)
        self.server.wait_until(
            lambda: not self.server.get_json("/api/costs")["sampling"]["settings_pending"],
            120, "the cost settings to be timed")
        costs = self.server.get_json("/api/costs")
        self.assertEqual(costs["policy"], "cost")
        self.assertIs(costs["ready"], True)
        self.assertEqual(costs["model"], "full")
        layers = costs["layers"]
        self.assertGreaterEqual(len(layers), 1)
        self.assertEqual(costs["sampling"]["failed"], 0)
        self.assertIs(costs["sampling"]["from_cache"], False)
        # 2^k masks, plus the all-visible one at the second and third sizes;
        # and, at two sizes, every cost setting's baseline next to each value.
        values = 2 * sum(1 + len(s["samples"]) for s in costs["settings"])
        self.assertEqual(costs["sampling"]["setting_renders"], values)
        self.assertEqual(costs["sampling"]["renders"], 2 ** len(layers) + 2 + values)
        self.assertLessEqual(costs["sampling"]["setting_seconds"], costs["sampling"]["seconds"])
        self.assertRegex(costs["scene_version"], "^[0-9a-f]{16}$")
        worker = costs["workers"][0]
        entries = worker["entries"]
        self.assertEqual([e["mask"] for e in entries], list(range(2 ** len(layers))))
        for entry in entries:
            expected = [name for i, name in enumerate(layers) if entry["mask"] >> i & 1]
            self.assertEqual(entry["visible"], expected)
            self.assertGreaterEqual(entry["samples"], 1)
            self.assertGreaterEqual(entry["mean_ms"], 0.0)
        # No assertion on the timings themselves: the machines are noisy
        # (bench/ measures them); only that they are there and sane.
        self.assertTrue(0.0 <= worker["resolution_exponent"] <= 2.0, worker)
        self.assertEqual([len(ms) for ms in worker["setting_ms"]],
                         [len(s["samples"]) for s in costs["settings"]])

    async def test_the_cost_settings_are_the_schemas_hinted_parameters(self):
        costs = self.server.get_json("/api/costs")
        schema = {p["name"]: p for p in self.server.get_json("/api/schema")["parameters"]}
        names = [s["name"] for s in costs["settings"]]
        # The effects switch passes on and off; each layer kind has its own.
        for expected in ("effects.ambient_occlusion", "effects.ao_samples",
                         "effects.depth_of_field", "effects.fog"):
            self.assertIn(expected, names)
        for setting in costs["settings"]:
            spec = schema[setting["name"]]
            self.assertIn(spec["type"], ("number", "integer"))
            self.assertEqual(setting["baseline"], spec["default"])
            for value in setting["samples"]:
                self.assertTrue(spec["min"] <= value <= spec["max"], setting)
            # A layer's setting matters only while the layer is visible.
            self.assertEqual(setting["layer"],
                             spec["group"] if spec["group"] in costs["layers"] else None)
            if setting["gate"] is not None:
                self.assertIn(setting["gate"], names)
        self.assertEqual(costs["settings"][names.index("effects.ao_samples")]["gate"],
                         "effects.ambient_occlusion")
        # /api/status names the same scene version.
        self.assertEqual(self.server.get_json("/api/status")["scene"]["version"],
                         costs["scene_version"])

    async def test_frames_refine_the_entry_of_their_mask(self):
        def samples_of(mask):
            return self.server.get_json("/api/costs")["workers"][0]["entries"][mask]["samples"]

        layers = self.server.get_json("/api/costs")["layers"]
        # Only the first layer visible: mask 1.
        params = {f"{name}.visible": i == 0 for i, name in enumerate(layers)}
        before = samples_of(1)
        client = await self.connect()
        for _ in range(3):
            message, _, _ = await client.frame(self.next_id(), params=params)
            # What the table estimated when the render was queued.
            self.assertGreaterEqual(message["estimate_ms"], 0.0)
        self.server.wait_until(lambda: samples_of(1) == before + 3, 10,
                               "three frames to refine mask 1")

    async def test_while_the_old_table_serves_a_reload_times_the_new_data(self):
        # unittest takes the methods in name order: this one comes after the
        # others on this server, so none waits for the settings it starts
        # timing (12 s a tier); the server stops with them half timed.
        costs = self.server.get_json("/api/costs")
        generation = costs["generation"]
        auth = {"Authorization": f"Bearer {TOKEN}"}
        status, _, body = self.server.http("POST", "/api/reload", headers=auth, body=b"")
        self.assertEqual(status, 202, body)
        client = await self.connect()
        await client.frame(self.next_id())  # served by the old table meanwhile
        self.server.wait_until(
            lambda: self.server.get_json("/api/costs")["generation"] == generation + 1,
            120, "the reloaded data's cost table")
        costs = self.server.get_json("/api/costs")
        # A reload samples again, never reads back.
        self.assertIs(costs["sampling"]["from_cache"], False)
        self.assertEqual(len(costs["workers"][0]["entries"]), 2 ** len(costs["layers"]))
        self.assertEqual(self.server.http("GET", "/readyz")[0], 200)

    async def test_a_restart_reads_the_table_back(self):
        # A reload before this one (run alone, or reordered) starts a build
        # whose masks are saved at once and whose settings follow: a restart
        # in between reads the masks only (seen under TSan in CI).
        self.server.wait_until(
            lambda: not self.server.get_json("/api/costs")["sampling"]["settings_pending"],
            120, "the cost settings to be timed")
        second = MarionServer(sampled_args(self._cache.name)).start()
        try:
            costs = second.get_json("/api/costs")
            self.assertIs(costs["sampling"]["from_cache"], True)
            self.assertEqual(len(costs["workers"][0]["entries"]), 2 ** len(costs["layers"]))
            self.assertEqual(costs["settings"], self.server.get_json("/api/costs")["settings"])
        finally:
            second.assert_stops_cleanly()

    async def test_a_restart_before_the_settings_are_timed_keeps_the_masks(self):
        # The masks are saved when they are timed (at /readyz); the settings,
        # timed after them while the server serves, take longer.
        second = MarionServer(sampled_args(self._partial.name)).start()
        try:
            costs = second.get_json("/api/costs")
            self.assertIs(costs["sampling"]["from_cache"], True)
            self.assertIs(costs["sampling"]["settings_pending"], True, "the copy had the masks only")
            self.assertEqual(len(costs["workers"][0]["entries"]), 2 ** len(costs["layers"]))
            # Nothing timed again: the masks came from the copy. (The settings
            # that follow are timed by the code a fresh start runs after its
            # masks, checked in setUpClass; waiting for them here took 30 s
            # of the release tier.)
            self.assertEqual(costs["sampling"]["renders"], 0)
        finally:
            second.assert_stops_cleanly()

    async def test_without_cost_settings_only_masks_and_sizes_are_timed(self):
        if marion_server.TIME_SCALE > 1:
            # The sampling plan's arithmetic; the sanitizers see the same
            # sampling threads in the tests above (14 s more under TSan).
            self.skipTest("checked in the release build")
        # Another table identity: sampled, not read back from the one above.
        third = MarionServer(sampled_args(self._cache.name) + ("--cost-settings", "off")).start()
        try:
            costs = third.get_json("/api/costs")
            self.assertIs(costs["sampling"]["from_cache"], False)
            self.assertEqual(costs["settings"], [])
            self.assertEqual(costs["sampling"]["renders"], 2 ** len(costs["layers"]) + 2)
            client = await marion_server.Client.connect(third.ws_url)
            try:
                await client.frame(1, params={"effects.ambient_occlusion": 0.5})
            finally:
                await client.close()
        finally:
            third.assert_stops_cleanly()


if __name__ == "__main__":
    marion_server.main()
