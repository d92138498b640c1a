#!/usr/bin/python3
"""Fault injection (MARION_FAULTS, pipeline/core FaultInjection.h): a render
that throws, a JPEG encoder that fails, a worker whose GPU context is lost, a
disk error in the processed-data cache. Each time the request in hand gets an
error, a lost worker is rebuilt (a new context, its data uploaded again) and
renders the same pixels as before, the other worker is unaffected, every
request is answered exactly once and the server stays up.

    /usr/bin/python3 tests/server/test_faults.py --server build/release/server/marion-server
"""
import json
import os
import subprocess
import tempfile
import unittest

import marion_server
from marion_server import MarionServer, ServerTestCase, pixel_difference, scaled

# Two workers dispatched in turn, so which worker a render reaches is known.
TWO_WORKERS = ("--balancer", "round-robin")


class FaultServerCase(ServerTestCase):
    """A class with its own two-worker server and MARION_FAULTS=FAULTS."""

    FAULTS = ""
    SERVER_ARGS = None  # started below, with two workers

    @classmethod
    def setUpClass(cls):
        cls._owns_server = False
        cls.server = MarionServer(TWO_WORKERS, {"MARION_FAULTS": cls.FAULTS}, workers=2).start()

    @classmethod
    def tearDownClass(cls):
        server, cls.server = cls.server, None
        server.assert_stops_cleanly()

    def workers(self):
        return {w["worker"]: w for w in self.server.get_json("/api/status")["workers"]}

    async def answers(self, client, count, **fields):
        """`count` renders in turn on one connection; every id answered once."""
        results = []
        for _ in range(count):
            id = self.next_id()
            message, jpeg = await client.render(id, **fields)
            self.assertIn(message["type"], ("frame", "error"), message)
            results.append((message, jpeg))
        return results


class ThrowingRenderAndEncoder(FaultServerCase):
    FAULTS = "render-throw:worker=0:after=1,encode-throw:worker=1:after=2"

    async def test_the_failing_request_gets_an_error_and_both_workers_serve_on(self):
        self.assertIn("fault injection is on", self.server.output(),
                      "the server says loudly that it fails on purpose")
        client = await self.connect()
        results = await self.answers(client, 10)
        errors = [m for m, _ in results if m["type"] == "error"]
        self.assertEqual(len(errors), 2, [m for m, _ in results])
        self.assertEqual({e["code"] for e in errors}, {"internal"}, errors)
        text = " ".join(e["message"] for e in errors)
        self.assertIn("render failed: injected fault render-throw", text)
        self.assertIn("JPEG encoding failed: injected fault encode-throw", text)
        frames = [m for m, _ in results if m["type"] == "frame"]
        self.assertEqual({f["worker"] for f in frames}, {0, 1}, "both workers still render")
        workers = self.eventually(lambda: self.check_counts(self.workers()))
        self.assertEqual(workers[0]["rebuilds"] + workers[1]["rebuilds"], 0,
                         "an exception in a render is no reason to rebuild the context")
        status, _, _ = self.server.http("GET", "/healthz")
        self.assertEqual(status, 200)

    def check_counts(self, workers):
        self.assertEqual(workers[0]["errors"], 1, workers)
        self.assertEqual(workers[1]["errors"], 1, workers)
        self.assertEqual(workers[0]["frames"] + workers[1]["frames"], 8, workers)
        return workers


class LostContext(FaultServerCase):
    # Worker 0's second render loses its context (as a GPU reset would).
    FAULTS = "context-lost:worker=0:after=1"

    async def test_a_lost_worker_is_rebuilt_renders_the_same_pixels_and_the_other_is_unaffected(self):
        client = await self.connect()
        other = await self.connect()
        camera = {"eye": [0.0, -40.0, 10.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0],
                  "fov_deg": 40.0}
        # Before the loss: one frame of the same state from each worker.
        before = {}
        for message, jpeg in await self.answers(client, 2, camera=camera):
            self.assertEqual(message["type"], "frame", message)
            before[message["worker"]] = marion_server.decode_jpeg(jpeg)
        self.assertEqual(set(before), {0, 1})

        # Worker 0's next render loses the context: that request gets an
        # error saying so; worker 1's meanwhile is a frame.
        lost, jpeg = await client.render(self.next_id(), camera=camera)
        self.assertEqual(lost["type"], "error", lost)
        self.assertEqual(lost["code"], "internal")
        self.assertIn("lost its GPU context", lost["message"])
        self.assertIn("send the render again", lost["message"])
        unaffected, _ = await other.render(self.next_id(), camera=camera)
        self.assertEqual((unaffected["type"], unaffected.get("worker")), ("frame", 1), unaffected)

        # The rebuilt worker renders again, the same pixels as before the loss.
        after = {}
        for message, jpeg in await self.answers(client, 4, camera=camera):
            self.assertEqual(message["type"], "frame", message)
            after.setdefault(message["worker"], marion_server.decode_jpeg(jpeg))
        self.assertIn(0, after, "the rebuilt worker takes renders again")
        differing = pixel_difference(before[0], after[0])
        self.assertLess(differing, 0.001, "the rebuilt worker renders what it rendered before")

        workers = self.workers()
        self.assertEqual(workers[0]["rebuilds"], 1, workers)
        self.assertTrue(workers[0]["ready"], workers)
        self.assertIsNone(workers[0]["error"], workers)
        self.assertEqual((workers[1]["rebuilds"], workers[1]["errors"]), (0, 0), workers)
        families, _ = self.server.metrics()
        rebuilds = families["marion_worker_rebuilds_total"]
        self.assertEqual(rebuilds.value(worker="0"), 1)
        self.assertEqual(rebuilds.value(worker="1"), 0)
        self.assertIn("rebuilt after losing its context", self.server.output())


def write_small_cell(folder):
    """A cell of an octahedron and two centre-lines, quick to process even
    under the sanitizers (each start below processes it from its files)."""
    with open(os.path.join(folder, "cell.obj"), "w") as obj:
        for v in ((6, 0, 0), (-6, 0, 0), (0, 6, 0), (0, -6, 0), (0, 0, 6), (0, 0, -6)):
            obj.write("v %d %d %d\n" % v)
        for f in ((1, 3, 5), (3, 2, 5), (2, 4, 5), (4, 1, 5),
                  (3, 1, 6), (2, 3, 6), (4, 2, 6), (1, 4, 6)):
            obj.write("f %d %d %d\n" % f)
    with open(os.path.join(folder, "tubes.swc"), "w") as swc:
        swc.write("1 0 -3 0 0 0.4 -1\n2 0 0 1 0 0.4 1\n3 0 3 0 1 0.4 2\n"
                  "4 0 0 -3 -1 0.3 -1\n5 0 0 0 -2 0.3 4\n6 0 0 3 -1 0.3 5\n")
    manifest = os.path.join(folder, "cell.json")
    with open(manifest, "w") as file:
        json.dump({"name": "fault-cell", "layers": [
            {"name": "membrane", "kind": "surface", "source": {"mesh": "cell.obj"}},
            {"name": "mitochondria", "kind": "fibres",
             "source": {"fibres": "tubes.swc", "units": "um"}}]}, file)
    return manifest


class CacheDiskErrors(unittest.TestCase):
    """The processed-data cache is an optimisation: a disk that cannot be
    written or read costs time, never data."""

    def setUp(self):
        self._tmp = tempfile.TemporaryDirectory(prefix="marion-fault-cache-")
        self.cache = os.path.join(self._tmp.name, "cache")
        self.addCleanup(self._tmp.cleanup)
        self.manifest = write_small_cell(self._tmp.name)

    def entries(self):
        return sorted(name for name in os.listdir(self.cache) if name.endswith(".mcache")) \
            if os.path.isdir(self.cache) else []

    async def first_frame(self, faults):
        server = MarionServer(("--cache-dir", self.cache, "--manifest", self.manifest),
                              {"MARION_FAULTS": faults}).start()
        try:
            client = await marion_server.Client.connect(server.ws_url)
            message, pixels, _ = await client.frame(1, width=320, height=180)
            await client.close()
            return pixels, server.output()
        finally:
            server.assert_stops_cleanly()

    def test_write_and_read_errors_lose_nothing(self):
        import asyncio
        pixels_unwritten, output = asyncio.run(self.first_frame("cache-write:times=0"))
        self.assertIn("cannot write the processed-data cache", output)
        self.assertIn("injected fault cache-write", output)
        self.assertEqual(self.entries(), [], "no entry was written, and no partial one left")

        self.assertGreater(float(pixels_unwritten.std()), 5.0, "the frame shows the cell")
        pixels_cached, _ = asyncio.run(self.first_frame(""))
        written = self.entries()
        self.assertTrue(written, f"the healthy disk gets the entries: {os.listdir(self.cache)}")

        pixels_unread, output = asyncio.run(self.first_frame("cache-read:times=0"))
        self.assertIn("injected fault cache-read", output)
        self.assertIn("rebuilding it", output)
        for pixels in (pixels_cached, pixels_unread):
            self.assertLess(pixel_difference(pixels_unwritten, pixels), 0.001,
                            "the cell rendered from rebuilt data is the same cell")
        self.assertEqual(self.entries(), written, "the unreadable entries were rebuilt")


class BadSpecification(unittest.TestCase):
    def test_a_bad_fault_specification_stops_the_start_with_a_clear_error(self):
        result = subprocess.run(
            [marion_server.SERVER, "--port", "0", "--host", "127.0.0.1"],
            env={**os.environ, "MARION_FAULTS": "render-throw:after=soon"},
            capture_output=True, text=True, timeout=scaled(60))
        self.assertEqual(result.returncode, 1, result.stderr)
        self.assertIn("after must be a whole number", result.stderr)


if __name__ == "__main__":
    marion_server.main()
