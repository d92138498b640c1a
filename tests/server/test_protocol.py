#!/usr/bin/python3
"""The WebSocket protocol of docs/protocol.md against one marion-server: hello
and welcome, frames and their JPEGs, replacement, concurrent clients, hostile
messages, the message size cap, clients that vanish or never read.

    /usr/bin/python3 tests/server/test_protocol.py --server build/release/server/marion-server
"""
import asyncio
import json
import os
import subprocess
import tempfile
import time

import websockets

import marion_server
from marion_server import Client, MarionServer, ServerTestCase, decode_jpeg, pixel_difference
from marion_server import check_server_message, strict_json, verbose
from marion_server import raw_ws_connect, raw_ws_frame, raw_ws_read_close, scaled

MAX_ID = 2 ** 53 - 1
# Small enough that a client which does not read exceeds it within seconds,
# large enough that no reading client in this module comes near it.
MAX_PENDING_BYTES = 1 << 20


def setUpModule():
    Protocol.server = MarionServer(["--max-pending-bytes", str(MAX_PENDING_BYTES)]).start()


def tearDownModule():
    server, Protocol.server = Protocol.server, None
    server.assert_stops_cleanly()


class Protocol(ServerTestCase):
    SERVER_ARGS = None  # the module's server
    welcome = None

    async def get_welcome(self):
        if Protocol.welcome is None:
            client = await self.connect()
            Protocol.welcome = await client.hello()
        return Protocol.welcome

    async def parameters(self):
        return {p["name"]: p for p in (await self.get_welcome())["schema"]["parameters"]}

    async def parameter_of_type(self, kind, prefer=()):
        """The name of a parameter of that schema type, the first of prefer if declared."""
        parameters = await self.parameters()
        for name in prefer:
            if name in parameters and parameters[name]["type"] == kind:
                return name
        names = [n for n, p in parameters.items() if p["type"] == kind]
        self.assertTrue(names, f"the schema declares no {kind} parameter")
        return names[0]


class Welcome(Protocol):
    async def test_hello_is_answered_with_a_valid_welcome(self):
        client = await self.connect()
        welcome = await client.hello()  # validated against welcome.schema.json
        self.assertEqual(welcome["protocol"], 1)
        self.assertGreaterEqual(len(welcome["layers"]), 1)
        parameters = {p["name"]: p for p in welcome["schema"]["parameters"]}
        self.assertGreaterEqual(len(parameters), 1)
        for layer in welcome["layers"]:
            self.assertIn(f"{layer['name']}.visible", parameters,
                          f"layer {layer['name']} has no visible parameter")
        for name, parameter in parameters.items():
            if parameter["type"] in ("number", "integer"):
                self.assertLessEqual(parameter["min"], parameter["max"], name)
                self.assertGreaterEqual(parameter["default"], parameter["min"], name)
                self.assertLessEqual(parameter["default"], parameter["max"], name)
        self.assertEqual(sorted(p["name"] for p in welcome["presets"]), ["high", "low", "medium"])
        limits = welcome["limits"]
        self.assertGreaterEqual(limits["max_width"], 1280)
        self.assertGreaterEqual(limits["max_height"], 720)
        self.assertGreaterEqual(limits["max_message_bytes"], 1024)

    async def test_hello_again_gives_the_same_welcome_and_unknown_fields_are_ignored(self):
        client = await self.connect()
        first = await client.hello()
        await client.send_json({"type": "hello", "client": "test", "version": [9, 9]})
        second, _ = await client.recv_message()
        self.assertEqual(second, first)

    async def test_hello_is_not_required_before_render(self):
        client = await self.connect()
        await client.frame(self.next_id())


class Frames(Protocol):
    async def test_frames_are_jpegs_of_exactly_the_size_asked(self):
        limits = (await self.get_welcome())["limits"]
        client = await self.connect()
        sizes = [(160, 90), (333, 211), (1, 1), (17, 3), (641, 359),
                 (limits["max_width"], 1), (1, limits["max_height"])]
        for width, height in sizes:
            with self.subTest(size=f"{width}x{height}"):
                id = self.next_id()
                message, _, jpeg = await client.frame(id, width, height)
                self.assertEqual(message["worker"], 0)  # the only worker
                # Only the cost balancer estimates (this server balances by queue).
                self.assertNotIn("estimate_ms", message)
                self.assertTrue(jpeg.startswith(b"\xff\xd8") and jpeg.endswith(b"\xff\xd9"))

    async def test_large_frames_are_encoded_in_strips_and_decode_whole(self):
        # The server's default --encode-threads follows the cores and the
        # workers (one here); a frame is cut into up to that many strips of
        # at least 48 Ki pixels, joined by restart markers (docs/protocol.md).
        threads = self.server.get_json("/api/status")["workers"][0]["encode_threads"]
        self.assertGreaterEqual(threads, 1)
        client = await self.connect()
        for width, height, strips in [(640, 360, min(threads, 4)), (160, 90, 1)]:
            with self.subTest(size=f"{width}x{height}"):
                _, _, jpeg = await client.frame(self.next_id(), width, height)
                scan = jpeg[jpeg.index(b"\xff\xda"):]
                markers = sum(scan.count(bytes([0xFF, 0xD0 + n])) for n in range(8))
                self.assertEqual(markers, strips - 1)
                self.assertEqual((b"\xff\xdd" in jpeg[:jpeg.index(b"\xff\xda")]), strips > 1)
                self.assertEqual(decode_jpeg(jpeg).shape[:2], (height, width))

    async def test_the_jpeg_follows_its_frame_at_once(self):
        # A closed loop, as a client dragging the camera runs it. A gap of
        # ~40 ms between the two messages is Nagle's algorithm waiting for
        # the client's delayed ACK (no TCP_NODELAY on the server's socket).
        client = await self.connect()
        gaps = []
        for _ in range(5):
            await client.send_json({"type": "render", "id": self.next_id(), "width": 160,
                                    "height": 90})
            text = await client.recv()
            arrived = time.monotonic()
            jpeg = await client.recv()
            gaps.append((time.monotonic() - arrived) * 1000)
            self.assertIsInstance(text, str)
            message = strict_json(text)
            check_server_message(message)
            self.assertEqual(message["type"], "frame", message)
            self.assertIsInstance(jpeg, bytes)
            self.assertEqual(len(jpeg), message["bytes"])
        gaps.sort()
        self.assertLess(gaps[2], scaled(20), f"ms between frame and JPEG: {gaps}")

    async def test_ids_at_both_ends_of_the_range_are_echoed(self):
        client = await self.connect()
        for id in (0, MAX_ID):
            message, _, _ = await client.frame(id)
            self.assertEqual(message["id"], id)

    async def test_same_request_gives_identical_bytes_and_nothing_is_remembered(self):
        visible = await self.parameter_of_type("bool", ["mitochondria.visible"])
        request = {"width": 333, "height": 211, "quality": 85,
                   "camera": {"eye": [4, -28, 10], "target": [0, 0, 0], "up": [0, 0, 1],
                              "fov_deg": 42}}
        client = await self.connect()
        _, _, first = await client.frame(self.next_id(), **request)
        _, _, second = await client.frame(self.next_id(), **request)
        self.assertEqual(first, second, "the same render twice gave different JPEG bytes")
        # A render with other parameters in between must leave no trace.
        await client.frame(self.next_id(), **request, params={visible: False, "effects.fog": 0.5})
        _, _, third = await client.frame(self.next_id(), **request)
        self.assertEqual(first, third, "a render changed what the next one looks like")
        other = await self.connect()
        _, _, fourth = await other.frame(self.next_id(), **request)
        self.assertEqual(first, fourth, "another connection got different bytes")

    async def test_hiding_or_showing_a_layer_changes_the_image(self):
        welcome = await self.get_welcome()
        parameters = await self.parameters()
        client = await self.connect()
        size = dict(width=320, height=180)
        _, base, _ = await client.frame(self.next_id(), **size)
        for layer in welcome["layers"]:
            name = f"{layer['name']}.visible"
            with self.subTest(parameter=name):
                flipped = not parameters[name]["default"]
                _, pixels, _ = await client.frame(self.next_id(), **size, params={name: flipped})
                changed = pixel_difference(base, pixels, tolerance=8)
                verbose(f"{name} = {flipped}: {changed:.4%} of the pixels changed")
                self.assertGreater(changed, 0.0005,
                                   f"{name} = {flipped} changed only {changed:.4%} of the pixels")

    async def test_no_camera_means_the_welcome_camera(self):
        camera = (await self.get_welcome())["camera"]
        client = await self.connect()
        _, default, _ = await client.frame(self.next_id(), 320, 180)
        _, explicit, _ = await client.frame(self.next_id(), 320, 180, camera=camera)
        same = pixel_difference(default, explicit)
        verbose(f"no camera against the welcome's: {same:.4%} of the pixels differ")
        self.assertLessEqual(same, 0.001)
        moved = dict(camera, eye=[camera["eye"][0] + 8, camera["eye"][1], camera["eye"][2]])
        _, other, _ = await client.frame(self.next_id(), 320, 180, camera=moved)
        changed = pixel_difference(default, other)
        verbose(f"eye moved by 8 µm: {changed:.4%} of the pixels changed")
        self.assertGreater(changed, 0.01, "moving the eye changed nothing")

    async def test_camera_defaults_for_up_and_fov(self):
        camera = (await self.get_welcome())["camera"]
        client = await self.connect()
        full = {"eye": camera["eye"], "target": camera["target"], "up": [0, 0, 1], "fov_deg": 40}
        _, explicit, _ = await client.frame(self.next_id(), camera=full)
        _, defaulted, _ = await client.frame(
            self.next_id(), camera={"eye": camera["eye"], "target": camera["target"]})
        same = pixel_difference(explicit, defaulted)
        verbose(f"up and fov_deg left out against given: {same:.4%} of the pixels differ")
        self.assertLessEqual(same, 0.001)

    async def test_quality_changes_the_size_of_the_jpeg(self):
        client = await self.connect()
        low, _, _ = await client.frame(self.next_id(), 320, 180, quality=10)
        high, _, _ = await client.frame(self.next_id(), 320, 180, quality=95)
        self.assertLess(low["bytes"], high["bytes"])

    async def test_presets_render_at_the_size_asked(self):
        client = await self.connect()
        for preset in ("low", "medium", "high"):
            with self.subTest(preset=preset):
                await client.frame(self.next_id(), 333, 211, preset=preset)

    async def test_marion_render_preset_writes_what_the_server_sends(self):
        # Both render through FrameRenderer (pipeline/scene): the preset's
        # settings, scale and JPEG quality, the framing camera at fov 40.
        render = os.environ.get("MARION_RENDER_EXE")
        if not render:
            self.skipTest("no MARION_RENDER_EXE (set by ctest)")
        client = await self.connect()
        with tempfile.TemporaryDirectory(prefix="marion-render-preset-") as folder:
            for preset in ("low", "high"):
                with self.subTest(preset=preset):
                    _, served, jpeg = await client.frame(self.next_id(), 333, 211, preset=preset)
                    out = os.path.join(folder, preset + ".jpg")
                    result = await asyncio.to_thread(
                        subprocess.run,
                        [render, "--width", "333", "--height", "211", "--preset", preset,
                         "--out", out, "--log-level", "warn"],
                        capture_output=True, text=True, timeout=scaled(120))
                    self.assertEqual(result.returncode, 0, result.stderr)
                    with open(out, "rb") as written:
                        data = written.read()
                    # The same pixels at the same JPEG quality: the same
                    # decoded image, to the byte.
                    differ = pixel_difference(served, decode_jpeg(data, 333, 211), tolerance=0)
                    verbose(f"preset {preset}: {differ:.4%} of the pixels differ, "
                            f"{len(jpeg)} bytes served, {len(data)} written")
                    self.assertEqual(differ, 0.0)

    async def test_both_colour_forms_give_the_same_colour(self):
        colour = await self.parameter_of_type("colour", ["membrane.colour", "effects.background"])
        client = await self.connect()
        _, default, _ = await client.frame(self.next_id(), 320, 180)
        _, hexadecimal, _ = await client.frame(self.next_id(), 320, 180,
                                               params={colour: "#10e0a0"})
        _, channels, _ = await client.frame(
            self.next_id(), 320, 180, params={colour: [0x10 / 255, 0xE0 / 255, 0xA0 / 255]})
        same = pixel_difference(hexadecimal, channels)
        changed = pixel_difference(default, hexadecimal)
        verbose(f"{colour}: #10e0a0 against [r, g, b] {same:.4%}, "
                f"against the default {changed:.4%}")
        self.assertLessEqual(same, 0.001)
        self.assertGreater(changed, 0.001, f"{colour} = #10e0a0 changed nothing")

    async def test_unknown_fields_are_ignored(self):
        client = await self.connect()
        plain = {"camera": {"eye": [0, -30, 12], "target": [0, 0, 0]}}
        _, _, expected = await client.frame(self.next_id(), **plain)
        _, _, extended = await client.frame(
            self.next_id(), future={"nested": [1, {"deeper": [None, True]}]}, priority=3,
            camera={"eye": [0, -30, 12], "target": [0, 0, 0], "roll_deg": 5})
        self.assertEqual(expected, extended)


class Concurrency(Protocol):
    async def test_twenty_clients_each_get_exactly_their_own_answers(self):
        async def client_session(index):
            client = await self.connect()
            answers = []
            frames = 0
            attempts = 0
            while frames < 3:
                attempts += 1
                self.assertLess(attempts, 40, f"client {index}: overloaded 40 times")
                id = 1_000_000 + index * 1000 + attempts
                # A size of its own, so a frame meant for another client shows.
                width, height = 100 + index, 60 + index
                await client.send_json({"type": "render", "id": id, "width": width,
                                        "height": height})
                message, jpeg = await client.recv_message(timeout=90)
                answers.append(message["id"])
                self.assertEqual(message["id"], id, f"client {index} got {message}")
                if message["type"] == "error" and message["code"] == "overloaded":
                    await asyncio.sleep(0.05)
                    continue
                self.assertEqual(message["type"], "frame", f"client {index}: {message}")
                self.assertEqual((message["width"], message["height"]), (width, height))
                decode_jpeg(jpeg, width, height)
                frames += 1
            # Nothing more may arrive for this client.
            with self.assertRaises(asyncio.TimeoutError):
                await client.recv(timeout=0.3)
            return answers

        results = await asyncio.gather(*(client_session(i) for i in range(20)))
        ids = [id for answers in results for id in answers]
        self.assertEqual(len(ids), len(set(ids)))


class Replacement(Protocol):
    async def test_a_burst_of_renders_is_answered_once_each_and_the_last_one_is_rendered(self):
        client = await self.connect()
        ids = [self.next_id() for _ in range(5)]
        for id in ids:
            await client.send_json({"type": "render", "id": id, "width": 640, "height": 360})
        answers = {}
        while len(answers) < len(ids):
            message, jpeg = await client.recv_message(timeout=60)
            self.assertIn(message["id"], ids, f"answer for an id never sent: {message}")
            self.assertNotIn(message["id"], answers, f"second answer for {message['id']}")
            self.assertIn(message["type"], ("frame", "dropped"), message)
            if message["type"] == "frame":
                decode_jpeg(jpeg, 640, 360)
            answers[message["id"]] = message
        with self.assertRaises(asyncio.TimeoutError):
            await client.recv(timeout=0.5)
        self.assertEqual(answers[ids[-1]]["type"], "frame", "the newest render was not rendered")
        dropped = [m for m in answers.values() if m["type"] == "dropped"]
        self.assertGreaterEqual(len(dropped), 1, "5 renders in one burst and none was replaced")
        for message in dropped:
            # Only a newer render replaces a waiting one: the one sent right after it.
            self.assertEqual(message["replaced_by"], ids[ids.index(message["id"]) + 1], message)

    async def test_replacement_is_per_connection(self):
        first, second = await self.connect(), await self.connect()
        a, b = self.next_id(), self.next_id()
        await first.send_json({"type": "render", "id": a, "width": 640, "height": 360})
        await second.send_json({"type": "render", "id": b, "width": 640, "height": 360})
        message_a, _ = await first.recv_message(timeout=60)
        message_b, _ = await second.recv_message(timeout=60)
        self.assertEqual((message_a["type"], message_a["id"]), ("frame", a))
        self.assertEqual((message_b["type"], message_b["id"]), ("frame", b))


class HostileInputs(Protocol):
    async def cases(self):
        """(name, message sent, expected code, expected id)."""
        parameters = await self.parameters()
        visible = await self.parameter_of_type("bool", ["mitochondria.visible"])
        number = await self.parameter_of_type("number", ["effects.fog"])
        integer = await self.parameter_of_type("integer", ["effects.ao_samples"])
        colour = await self.parameter_of_type("colour", ["membrane.colour"])
        low, high = parameters[number]["min"], parameters[number]["max"]
        limits = (await self.get_welcome())["limits"]
        misspelt = visible[:-2] + visible[-1] + visible[-2]  # "...visibel"

        def render(id=None, **fields):
            message = {"type": "render", "width": 160, "height": 90, **fields}
            if id is not None:
                message["id"] = id
            return json.dumps(message)

        def camera(id, **fields):
            base = {"eye": [0, -30, 12], "target": [0, 0, 0]}
            return render(id, camera={**base, **fields})

        deep = lambda depth: ('{"type":"render","id":5,"width":160,"height":90,"x":'
                              + "[" * (depth - 1) + "]" * (depth - 1) + "}")
        return [
            ("not JSON", "hello there", "bad_json", None),
            ("empty text", "", "bad_json", None),
            ("truncated", '{"type": "render", "id": 3, "width": 16', "bad_json", None),
            ("NaN literal", '{"type":"render","id":3,"width":NaN,"height":90}', "bad_json", None),
            ("Infinity literal", '{"type":"render","id":3,"width":160,"height":90,'
             '"camera":{"eye":[Infinity,0,0],"target":[0,0,0]}}', "bad_json", None),
            ("number overflow", '{"type":"render","id":3,"width":160,"height":90,'
             '"camera":{"eye":[1e400,0,0],"target":[0,0,0]}}', "bad_json", None),
            ("negative overflow", '{"type":"render","id":3,"width":160,"height":90,'
             '"camera":{"eye":[-1e400,0,0],"target":[0,0,0]}}', "bad_json", None),
            ("nesting 33 deep", deep(33), "bad_json", None),
            ("nesting 200 deep", deep(200), "bad_json", None),
            ("array", '[{"type": "hello"}]', "bad_type", None),
            ("string", '"render"', "bad_type", None),
            ("number", "42", "bad_type", None),
            ("null", "null", "bad_type", None),
            ("unknown type", '{"type": "frame"}', "bad_type", None),
            ("type not a string", '{"type": 5}', "bad_type", None),
            ("missing type", '{"width": 160, "height": 90}', "missing_field", None),
            ("missing id", render(), "missing_field", None),
            ("missing width", json.dumps({"type": "render", "id": 11, "height": 90}),
             "missing_field", 11),
            ("missing height", json.dumps({"type": "render", "id": 12, "width": 160}),
             "missing_field", 12),
            ("id a string", render("7"), "bad_type", None),
            ("id a bool", render(True), "bad_type", None),
            ("id 1.5", render(1.5), "out_of_range", None),
            ("id negative", render(-1), "out_of_range", None),
            ("id 2^53", render(2 ** 53), "out_of_range", None),
            ("width a string", render(13, width="640"), "bad_type", 13),
            ("width zero", render(14, width=0), "out_of_range", 14),
            ("width negative", render(15, width=-5), "out_of_range", 15),
            ("height zero", render(16, height=0), "out_of_range", 16),
            ("width 100000", render(17, width=100000), "too_large", 17),
            ("height above the cap", render(18, height=limits["max_height"] + 1), "too_large", 18),
            ("quality 0", render(19, quality=0), "out_of_range", 19),
            ("quality 101", render(20, quality=101), "out_of_range", 20),
            ("quality a string", render(21, quality="high"), "bad_type", 21),
            ("camera not an object", render(22, camera=[0, -30, 12]), "bad_type", 22),
            ("camera without eye", render(23, camera={"target": [0, 0, 0]}), "missing_field", 23),
            ("eye of 2 numbers", camera(24, eye=[0, -30]), "bad_type", 24),
            ("eye with a string", camera(25, eye=[0, "-30", 12]), "bad_type", 25),
            ("eye equal to target", camera(26, eye=[1, 2, 3], target=[1, 2, 3]),
             "out_of_range", 26),
            ("up parallel to the view", camera(27, eye=[0, -30, 0], up=[0, 1, 0]),
             "out_of_range", 27),
            ("up antiparallel to the view", camera(28, eye=[0, -30, 0], up=[0, -2, 0]),
             "out_of_range", 28),
            ("up zero", camera(29, up=[0, 0, 0]), "out_of_range", 29),
            ("fov 0", camera(30, fov_deg=0), "out_of_range", 30),
            ("fov 1", camera(31, fov_deg=1), "out_of_range", 31),
            ("fov 179", camera(32, fov_deg=179), "out_of_range", 32),
            ("fov 200", camera(33, fov_deg=200), "out_of_range", 33),
            ("fov a string", camera(34, fov_deg="40"), "bad_type", 34),
            ("params not an object", render(35, params=[visible, False]), "bad_type", 35),
            ("unknown parameter", render(36, params={misspelt: False}), "unknown_parameter", 36),
            ("number above max", render(37, params={number: high + 1}), "out_of_range", 37),
            ("number below min", render(38, params={number: low - 1}), "out_of_range", 38),
            ("integer above max", render(39, params={integer: parameters[integer]["max"] + 1}),
             "out_of_range", 39),
            ("bool given a number", render(40, params={visible: 1}), "bad_type", 40),
            ("number given a string", render(41, params={number: str(low)}), "bad_type", 41),
            ("colour given a bool", render(42, params={colour: True}), "bad_type", 42),
            ("colour channel above 1", render(43, params={colour: [2, 0, 0]}), "out_of_range", 43),
            ("binary garbage", b"\x00\x01\x02", "bad_type", None),
            ("binary holding a render", render(44).encode(), "bad_type", None),
        ], misspelt, visible

    async def test_each_hostile_message_gets_its_error_and_the_connection_still_renders(self):
        cases, misspelt, visible = await self.cases()
        client = await self.connect()
        for name, sent, code, id in cases:
            with self.subTest(case=name):
                if not client.open:
                    # A case before closed it (a failure reported there): the
                    # next case gets a connection of its own.
                    client = await self.connect()
                await client.send(sent)
                try:
                    message, _ = await client.recv_message()
                except websockets.ConnectionClosed as closed:
                    self.fail(f"{name}: {sent[:120]!r} closed the connection: {closed}")
                self.assertEqual(message["type"], "error", f"{name}: {sent[:120]!r} → {message}")
                self.assertEqual((message["code"], message["id"]), (code, id),
                                 f"{name}: {sent[:120]!r} → {message}")
                if code == "unknown_parameter":
                    self.assertIn(visible, message["message"],
                                  f"no suggestion for {misspelt}: {message}")
                await client.frame(self.next_id())

    async def test_nesting_of_32_is_allowed(self):
        client = await self.connect()
        id = self.next_id()
        # The object itself is level 1: 31 arrays inside make 32 levels.
        await client.send('{"type":"render","id":%d,"width":160,"height":90,"x":%s%s}'
                          % (id, "[" * 31, "]" * 31))
        message, _ = await client.recv_message()
        self.assertEqual((message["type"], message["id"]), ("frame", id), message)

    async def test_valid_edge_values_render(self):
        colour = await self.parameter_of_type("colour", ["membrane.colour"])
        client = await self.connect()
        await client.frame(self.next_id(), quality=1)
        await client.frame(self.next_id(), quality=100)
        await client.frame(self.next_id(), camera={"eye": [0, -30, 12], "target": [0, 0, 0],
                                                   "fov_deg": 1.5})
        await client.frame(self.next_id(), camera={"eye": [0, -30, 12], "target": [0, 0, 0],
                                                   "fov_deg": 178.5})
        await client.frame(self.next_id(), params={colour: "#AbCdEf"})
        await client.frame(self.next_id(), params={colour: [0, 1, 0.5]})


class MessageSize(Protocol):
    async def test_a_message_at_the_cap_renders_and_one_byte_more_closes_with_1009(self):
        cap = (await self.get_welcome())["limits"]["max_message_bytes"]
        client = await self.connect()

        def padded(id, size):
            message = json.dumps({"type": "render", "id": id, "width": 160, "height": 90,
                                  "padding": ""})
            return message.replace('"padding": ""', '"padding": "' + "x" * (size - len(message))
                                   + '"')

        id = self.next_id()
        at_cap = padded(id, cap)
        self.assertEqual(len(at_cap.encode()), cap)
        await client.send(at_cap)
        message, _ = await client.recv_message()
        self.assertEqual((message["type"], message["id"]), ("frame", id), message)

        await client.send(padded(self.next_id(), cap + 1))
        code, reason, messages = await client.wait_closed(timeout=10)
        self.assertEqual(code, 1009, f"closed with {code} {reason!r} after {messages}")
        fresh = await self.connect()
        await fresh.frame(self.next_id())


class VanishingClients(Protocol):
    async def test_clients_that_leave_mid_render_do_not_hurt_the_server(self):
        for attempt in range(10):
            client = await Client.connect(self.server.ws_url)
            await client.send_json({"type": "render", "id": self.next_id(), "width": 640,
                                    "height": 360})
            if attempt % 2:
                client.ws.transport.abort()  # TCP gone, no close handshake
            else:
                await client.close()
        other = await self.connect()
        for _ in range(3):
            await other.frame(self.next_id())
        await other.close()
        self.server.wait_idle()
        self.assertIsNone(self.server.process.poll(), "the server exited")


class SlowReaders(Protocol):
    async def test_a_client_that_never_reads_does_not_stall_others_and_is_dropped(self):
        host, port = self.server.host, self.server.port
        sock, pending = await asyncio.to_thread(raw_ws_connect, host, port)
        stop = asyncio.Event()

        def flood():
            """Big renders (1920x1080 at quality 100, about 0.5 MB each,
            rendered at the low preset's scale so they come fast) five a
            second, until told to stop or until the server refuses them."""
            sent = 0
            sock.settimeout(scaled(2))
            while not stop.is_set():
                payload = json.dumps({"type": "render", "id": 5_000_000 + sent, "width": 1920,
                                      "height": 1080, "quality": 100, "preset": "low",
                                      "camera": {"eye": [sent % 7, -30, 12], "target": [0, 0, 0]}})
                try:
                    sock.sendall(raw_ws_frame(0x1, payload.encode()))
                except OSError as error:  # socket.timeout included
                    return sent, f"send failed: {error!r}"
                sent += 1
                time.sleep(0.2)
            return sent, "stopped"

        flooding = asyncio.create_task(asyncio.to_thread(flood))
        try:
            await asyncio.sleep(0.5)
            reader = await self.connect()
            slowest = 0.0
            for _ in range(6):
                started = time.monotonic()
                await reader.frame(self.next_id())
                slowest = max(slowest, time.monotonic() - started)
                await asyncio.sleep(0.2)
            self.assertLess(slowest, scaled(5), f"a reading client waited {slowest:.1f} s")
            await reader.close()
            # More than --max-pending-bytes now waits for the flooding client:
            # the server must let it go.
            connections = lambda: self.server.get_json("/api/status")["connections"]
            deadline = time.monotonic() + scaled(30)
            while connections() > 0 and time.monotonic() < deadline:
                await asyncio.sleep(0.2)
            dropped = connections() == 0
        finally:
            stop.set()
            sent, why = await flooding
        self.assertTrue(dropped, f"the server still holds a client that read nothing after "
                        f"{sent} renders of 0.5 MB ({why})")
        # Whether a close frame gets through the full buffers depends on the
        # server's teardown; one that does must say 1008.
        code, reason, frames = await asyncio.to_thread(raw_ws_read_close, sock, pending, 30)
        sock.close()
        self.assertIn(code, (1008, None), f"closed with {code} {reason!r} after {frames} frames")
        self.server.wait_idle()


if __name__ == "__main__":
    marion_server.main()
