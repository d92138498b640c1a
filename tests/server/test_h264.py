#!/usr/bin/python3
"""H.264 beside JPEG (docs/protocol.md, "Codecs"): a hello that lists "h264"
first gets each frame as one Annex-B access unit of the connection's own
stream, which decodes (PyAV, on Debian's FFmpeg) to the picture the JPEG of
the same render shows; keyframes come on the first frame, a new size, a new
hello, a new connection and on request, and nowhere else; replaced renders
never break the chain; a client that asks for a codec the server does not
send gets JPEG and a warning in its welcome. A tour's H.264 viewers share
one stream beside the presenter's JPEGs, each joining on a keyframe and
shown JPEG whenever it cannot take the next unit.

The floor: an H.264 frame and the JPEG of the same render, both at the
default quality 85, agree within 32 dB PSNR (they measure 36 to 40 dB on the
built-in cell here; two lossy codings of one picture, not one against the
original).

    /usr/bin/python3 tests/server/test_h264.py --server build/release/server/marion-server
"""
import asyncio
import json
import math
import socket
import threading

import av

import marion_server
from marion_server import ServerTestCase, decode_jpeg, psnr, verbose

CAMERA = {"eye": [0, -30, 12], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 40}
WIDTH, HEIGHT = 320, 180
FLOOR_DB = 32.0
UNCACHED = ("--frame-cache-mb", "0")


def orbited(degrees):
    return marion_server.orbited(CAMERA, degrees)


class Decoder:
    """A client's H.264 decoder: every unit in the order it came, each giving
    one picture at once (the stream has no reordering delay)."""

    def __init__(self):
        self.context = av.CodecContext.create("h264", "r")

    def decode(self, unit, width, height):
        frames = self.context.decode(av.Packet(unit))
        if len(frames) != 1:
            raise AssertionError(f"an access unit of {len(unit)} bytes gave {len(frames)} "
                                 "pictures, not one at once")
        frame = frames[0]
        # Coded at even sizes: the picture is the top-left width x height.
        if (frame.width, frame.height) != (width + width % 2, height + height % 2):
            raise AssertionError(f"decoded {frame.width}x{frame.height} for {width}x{height}")
        rgb = frame.reformat(format="rgb24", src_colorspace="ITU709").to_ndarray()
        return rgb[:height, :width]


def nal_types(unit):
    """The NAL unit types of an Annex-B access unit, in order."""
    types = []
    i = 0
    while True:
        i = unit.find(b"\x00\x00\x01", i)
        if i < 0 or i + 3 >= len(unit):
            return types
        types.append(unit[i + 3] & 0x1F)
        i += 3


async def hello(client, codecs=None):
    message = {"type": "hello"}
    if codecs is not None:
        message["codecs"] = codecs
    await client.send_json(message)
    welcome, _ = await client.recv_answer()
    assert welcome["type"] == "welcome", welcome
    return welcome


async def frame_of(client, id, width=WIDTH, height=HEIGHT, **fields):
    message, picture = await client.render(id, width, height, **fields)
    if message["type"] != "frame":
        raise AssertionError(f"render {id}: expected a frame, got {message}")
    return message, picture


class Negotiation(ServerTestCase):
    SERVER_ARGS = UNCACHED

    async def test_the_welcome_lists_the_codecs_and_says_which_was_chosen(self):
        client = await self.connect()
        welcome = await hello(client)
        self.assertEqual(welcome["codecs"], ["jpeg", "h264"])
        self.assertEqual(welcome["codec"], "jpeg")  # no codecs asked: JPEG
        self.assertNotIn("warnings", welcome)
        self.assertGreaterEqual(welcome["limits"]["max_pixels"], 1920 * 1080)
        message, _ = await frame_of(client, self.next_id())
        self.assertEqual((message["codec"], message["keyframe"]), ("jpeg", True))

        welcome = await hello(client, ["h264", "jpeg"])
        self.assertEqual(welcome["codec"], "h264")
        self.assertNotIn("warnings", welcome)
        welcome = await hello(client, ["jpeg", "h264"])
        self.assertEqual(welcome["codec"], "jpeg")

    async def test_an_unknown_codec_gets_jpeg_and_a_warning(self):
        client = await self.connect()
        welcome = await hello(client, ["vp9"])
        self.assertEqual(welcome["codec"], "jpeg")
        self.assertTrue(any("vp9" in warning for warning in welcome["warnings"]),
                        welcome["warnings"])
        message, picture = await frame_of(client, self.next_id())
        self.assertEqual(message["codec"], "jpeg")
        decode_jpeg(picture, WIDTH, HEIGHT)
        # Known names after unknown ones still count, in order.
        welcome = await hello(client, ["av1", "h264"])
        self.assertEqual(welcome["codec"], "h264")
        self.assertEqual(len(welcome["warnings"]), 1, welcome["warnings"])

    async def test_bad_codec_fields_are_clear_errors(self):
        client = await self.connect()
        for codecs in ("h264", [1], [""], ["x" * 40], ["jpeg"] * 9):
            await client.send_json({"type": "hello", "codecs": codecs})
            message, _ = await client.recv_answer()
            self.assertEqual((message["type"], message["code"]), ("error", "bad_type"), message)
            self.assertIn("hello.codecs", message["message"])
        # h264 for one frame needs a connection that chose it.
        message, _ = await client.render(self.next_id(), WIDTH, HEIGHT, codec="h264")
        self.assertEqual(message["code"], "out_of_range")
        self.assertIn("hello", message["message"])
        for field, value, code in (("codec", "png", "out_of_range"), ("codec", 264, "bad_type"),
                                   ("keyframe", "yes", "bad_type")):
            message, _ = await client.render(self.next_id(), WIDTH, HEIGHT, **{field: value})
            self.assertEqual(message["code"], code, (field, value, message))
        # Over the pixel cap, which the welcome states.
        welcome = await hello(client)
        cap = welcome["limits"]["max_pixels"]
        side = int(math.isqrt(cap)) + 2
        if side <= welcome["limits"]["max_width"] and side <= welcome["limits"]["max_height"]:
            message, _ = await client.render(self.next_id(), side, side)
            self.assertEqual(message["code"], "too_large", message)
            self.assertIn("max_pixels", message["message"])


class Stream(ServerTestCase):
    SERVER_ARGS = UNCACHED

    async def test_every_frame_decodes_to_the_picture_of_its_jpeg(self):
        video = await self.connect()
        await hello(video, ["h264", "jpeg"])
        still = await self.connect()
        await hello(still)
        decoder = Decoder()
        worst = math.inf
        sizes = []
        for step in range(6):
            camera = orbited(0.7 * step)
            message, unit = await frame_of(video, self.next_id(), camera=camera)
            self.assertEqual(message["codec"], "h264")
            self.assertEqual(message["keyframe"], step == 0, message)
            self.assertEqual(message["bytes"], len(unit))
            types = nal_types(unit)
            if step == 0:
                # SPS and PPS before the IDR slice: the unit decodes alone.
                self.assertLess(types.index(7), types.index(5), types)
                self.assertLess(types.index(8), types.index(5), types)
            else:
                self.assertNotIn(5, types)
                self.assertIn(1, types)
            picture = decoder.decode(unit, WIDTH, HEIGHT)
            reference, jpeg = await frame_of(still, self.next_id(), camera=camera)
            self.assertEqual(reference["codec"], "jpeg")
            worst = min(worst, psnr(decode_jpeg(jpeg, WIDTH, HEIGHT), picture))
            sizes.append((len(unit), len(jpeg)))
        verbose(f"H.264 against JPEG: worst {worst:.1f} dB; bytes (h264, jpeg) {sizes}")
        self.assertGreater(worst, FLOOR_DB)
        # A small camera step costs a fraction of the JPEG.
        predicted = sum(h for h, _ in sizes[1:])
        jpegs = sum(j for _, j in sizes[1:])
        self.assertLess(predicted, 0.6 * jpegs, sizes)

    async def test_keyframes_come_where_the_rules_say_and_nowhere_else(self):
        client = await self.connect()
        await hello(client, ["h264"])
        decoder = Decoder()

        async def keyframe(width=WIDTH, height=HEIGHT, **fields):
            message, unit = await frame_of(client, self.next_id(), width, height,
                                           camera=orbited(self.next_id() % 7), **fields)
            self.assertEqual(message["codec"], "h264")
            decoder.decode(unit, width, height)  # the chain decodes throughout
            return message["keyframe"]

        self.assertTrue(await keyframe(), "the first frame")
        self.assertFalse(await keyframe())
        self.assertTrue(await keyframe(keyframe=True), "asked for")
        self.assertFalse(await keyframe())
        self.assertTrue(await keyframe(240, 136), "a new size")
        self.assertFalse(await keyframe(240, 136))
        self.assertTrue(await keyframe(WIDTH, HEIGHT), "the old size again")
        self.assertFalse(await keyframe(keyframe=False))
        # An odd size is coded one pixel larger, its edge repeated.
        self.assertTrue(await keyframe(161, 91))
        self.assertFalse(await keyframe(161, 91))
        # A new hello starts a new stream (a client's new decoder).
        await hello(client, ["h264"])
        decoder = Decoder()
        self.assertTrue(await keyframe(161, 91), "after a hello")
        # A JPEG for one frame (a resting frame) leaves the stream as it was.
        message, jpeg = await frame_of(client, self.next_id(), codec="jpeg",
                                       camera=orbited(1))
        self.assertEqual((message["codec"], message["keyframe"]), ("jpeg", True))
        decode_jpeg(jpeg, WIDTH, HEIGHT)
        self.assertFalse(await keyframe(161, 91), "the stream goes on after a JPEG")
        # A new connection is a new stream.
        again = await self.connect()
        await hello(again, ["h264"])
        message, unit = await frame_of(again, self.next_id())
        self.assertTrue(message["keyframe"])
        Decoder().decode(unit, WIDTH, HEIGHT)

        metrics = self.server.metrics()[0]
        self.assertGreaterEqual(metrics["marion_h264_keyframes_total"].total(), 6)
        self.assertGreater(metrics["marion_h264_frames_total"].total(),
                           metrics["marion_h264_keyframes_total"].total())

    async def test_replaced_renders_never_break_the_chain(self):
        client = await self.connect()
        await hello(client, ["h264"])
        decoder = Decoder()
        ids = [self.next_id() for _ in range(12)]
        # Sent at once: the waiting ones are replaced before they are
        # rendered, so no unit is coded that the client does not get.
        for step, id in enumerate(ids):
            await client.send_json({"type": "render", "id": id, "width": WIDTH,
                                    "height": HEIGHT, "camera": orbited(0.5 * step)})
        keyframes = 0
        answered = set()
        while ids[-1] not in answered:
            message, unit = await client.recv_answer()
            answered.add(message["id"])
            if message["type"] == "dropped":
                continue
            self.assertEqual(message["type"], "frame", message)
            keyframes += message["keyframe"]
            decoder.decode(unit, WIDTH, HEIGHT)
        self.assertEqual(answered, set(ids))
        self.assertEqual(keyframes, 1)


class Cache(ServerTestCase):
    """With the frame cache: an H.264 connection's hit is the cached JPEG;
    its own frames are not kept (only another's wait would make them JPEGs
    too)."""
    SERVER_ARGS = ("--frame-cache-mb", "64", "--reproject", "off")

    async def test_hits_are_jpeg_and_h264_frames_are_not_kept(self):
        video = await self.connect()
        await hello(video, ["h264"])
        still = await self.connect()
        await hello(still)
        shown = orbited(3)
        message, _ = await frame_of(still, self.next_id(), camera=shown)
        self.assertEqual(message["cache"], "miss")
        message, jpeg = await frame_of(video, self.next_id(), camera=shown)
        self.assertEqual((message["cache"], message["codec"], message["keyframe"]),
                         ("hit", "jpeg", True))
        decode_jpeg(jpeg, WIDTH, HEIGHT)
        own = orbited(4)
        message, unit = await frame_of(video, self.next_id(), camera=own)
        self.assertEqual((message["cache"], message["codec"]), ("miss", "h264"))
        # Its first H.264 frame, after the hit, is the stream's IDR.
        self.assertTrue(message["keyframe"])
        Decoder().decode(unit, WIDTH, HEIGHT)
        message, _ = await frame_of(still, self.next_id(), camera=own)
        self.assertEqual(message["cache"], "miss")


class Off(ServerTestCase):
    SERVER_ARGS = UNCACHED + ("--h264-encoder", "off")

    async def test_off_sends_jpeg_and_says_why(self):
        client = await self.connect()
        welcome = await hello(client, ["h264", "jpeg"])
        self.assertEqual(welcome["codecs"], ["jpeg"])
        self.assertEqual(welcome["codec"], "jpeg")
        self.assertTrue(any("off" in warning for warning in welcome["warnings"]))
        message, jpeg = await frame_of(client, self.next_id())
        self.assertEqual(message["codec"], "jpeg")
        decode_jpeg(jpeg, WIDTH, HEIGHT)
        status = self.server.get_json("/api/status")
        self.assertIsNone(status["h264"])


async def next_frame(client):
    """The next frame message and its picture, past tour and schema messages."""
    while True:
        message, picture = await client.recv_message()
        if message["type"] == "frame":
            return message, picture


async def tour_start(presenter):
    await presenter.send_json({"type": "tour", "action": "start"})
    while True:
        message, _ = await presenter.recv_message()
        if message["type"] == "tour" and message["action"] == "started":
            return message["tour"]


async def tour_join(viewer, tour, **fields):
    await viewer.send_json({"type": "tour", "action": "join", "tour": tour, **fields})
    while True:
        message, _ = await viewer.recv_message()
        if message["type"] == "tour" and message["action"] == "joined":
            return message


class ViewerReader(threading.Thread):
    """Reads a raw WebSocket's messages as they come, on a thread of its own."""

    def __init__(self, sock):
        super().__init__(daemon=True)
        self.sock = sock
        self.messages = []
        self.lock = threading.Lock()
        self.stopping = threading.Event()
        self.start()

    def run(self):
        buffer = bytearray()
        self.sock.settimeout(0.1)
        while not self.stopping.is_set():
            try:
                chunk = self.sock.recv(1 << 20)
            except socket.timeout:
                continue
            if not chunk:
                return
            buffer += chunk
            for opcode, payload in marion_server.raw_ws_take_frames(buffer):
                with self.lock:
                    self.messages.append(json.loads(payload) if opcode == 0x1 else payload)

    def read(self):
        """The messages read so far."""
        with self.lock:
            return list(self.messages)

    def stop(self):
        self.stopping.set()
        self.join(timeout=5)


def frames_of(messages):
    """The (frame message, picture) pairs among raw messages."""
    return [(m, messages[i + 1]) for i, m in enumerate(messages[:-1])
            if isinstance(m, dict) and m.get("type") == "frame"]


def metric(server, name):
    return server.metrics()[0][name].total()


class Tour(ServerTestCase):
    """A tour's H.264 viewers share one stream, encoded once per presented
    frame beside the JPEG its presenter and JPEG viewers get."""
    SERVER_ARGS = UNCACHED

    async def present(self, presenter, step, width=WIDTH, height=HEIGHT, **fields):
        """The presenter renders (its frames are JPEG): (id, JPEG)."""
        id = self.next_id()
        await presenter.send_json({"type": "render", "id": id, "width": width,
                                   "height": height, "camera": orbited(3 * step), **fields})
        while True:
            message, jpeg = await next_frame(presenter)
            if message["id"] == id:
                self.assertEqual(message["codec"], "jpeg")
                return id, jpeg

    def check_unit(self, decoder, message, unit, jpeg, width=WIDTH, height=HEIGHT):
        """An H.264 tour frame decodes, in order, to the picture of the
        presenter's JPEG of the same render."""
        picture = decoder.decode(unit, width, height)
        db = psnr(picture, decode_jpeg(jpeg, width, height))
        verbose(f"tour frame {message['id']} ({'IDR' if message['keyframe'] else 'P'}, "
                f"{len(unit)} bytes): {db:.1f} dB")
        self.assertGreaterEqual(db, FLOOR_DB, message)

    async def test_h264_viewers_share_one_stream_and_join_on_a_keyframe(self):
        presenter = await self.connect()
        await hello(presenter, ["h264"])
        tour = await tour_start(presenter)
        first, first_jpeg = await self.present(presenter, 0)
        jpeg_viewer = await self.connect()
        video = await self.connect()
        await hello(video, ["h264", "jpeg"])
        await tour_join(jpeg_viewer, tour)
        await tour_join(video, tour)
        # Joining, each is shown the last frame as it is: its JPEG.
        for viewer in (jpeg_viewer, video):
            message, picture = await next_frame(viewer)
            self.assertEqual((message["id"], message["codec"], message["tour"], picture),
                             (first, "jpeg", tour, first_jpeg))
        units_before = metric(self.server, "marion_h264_frames_total")

        decoder = Decoder()
        presented = [await self.present(presenter, step) for step in range(1, 5)]
        for index, (id, jpeg) in enumerate(presented):
            message, picture = await next_frame(jpeg_viewer)
            self.assertEqual((message["id"], message["codec"], picture), (id, "jpeg", jpeg))
            message, unit = await next_frame(video)
            self.assertEqual((message["id"], message["codec"], message["tour"]),
                             (id, "h264", tour))
            # The first after the join is an IDR, the others predicted.
            self.assertEqual(message["keyframe"], index == 0, message)
            self.assertEqual(5 in nal_types(unit), index == 0)
            self.assertEqual(message["bytes"], len(unit))
            self.check_unit(decoder, message, unit, jpeg)
        # One encode per frame for the tour, whatever its number of viewers.
        self.assertEqual(metric(self.server, "marion_h264_frames_total"),
                         units_before + len(presented))

        # A second H.264 viewer: the next frame is an IDR, for both.
        late = await self.connect()
        await hello(late, ["h264"])
        await tour_join(late, tour)
        message, picture = await next_frame(late)
        self.assertEqual((message["codec"], picture), ("jpeg", presented[-1][1]))
        late_decoder = Decoder()
        id, jpeg = await self.present(presenter, 5)
        for viewer, viewer_decoder in ((video, decoder), (late, late_decoder)):
            message, unit = await next_frame(viewer)
            self.assertEqual((message["id"], message["codec"], message["keyframe"]),
                             (id, "h264", True))
            self.check_unit(viewer_decoder, message, unit, jpeg)
        message, picture = await next_frame(jpeg_viewer)
        self.assertEqual((message["codec"], picture), ("jpeg", jpeg))

        # Staying (a join again, as the web client does against the idle
        # timeout) costs nobody an IDR; one whose decoder lost its place
        # asks with "keyframe", at most once a second for the whole tour.
        await tour_join(video, tour)
        id, jpeg = await self.present(presenter, 6)
        message, unit = await next_frame(video)
        self.assertEqual((message["codec"], message["keyframe"]), ("h264", False))
        self.check_unit(decoder, message, unit, jpeg)
        await next_frame(late)
        await asyncio.sleep(1.1)  # past the last request's second (the late join)
        await tour_join(late, tour, keyframe=True)
        id, jpeg = await self.present(presenter, 7)
        message, picture = await next_frame(late)
        # Until the IDR the viewer is shown JPEG: this frame was on its way
        # or is the IDR itself.
        if message["codec"] == "jpeg":
            self.assertEqual(picture, jpeg)
            id, jpeg = await self.present(presenter, 8)
            message, picture = await next_frame(late)
        self.assertEqual((message["id"], message["codec"], message["keyframe"]),
                         (id, "h264", True))
        self.assertEqual(message["keyframe"], True)
        self.check_unit(Decoder(), message, picture, jpeg)

    async def test_a_viewer_that_falls_behind_is_shown_jpeg_until_a_keyframe(self):
        presenter = await self.connect()
        tour = await tour_start(presenter)
        # An H.264 viewer with a tiny receive window that reads nothing
        # while the tour goes on.
        slow, pending = marion_server.raw_ws_connect(self.server.host, self.server.port,
                                                     receive_buffer=4096)
        for message in ({"type": "hello", "codecs": ["h264"]},
                        {"type": "tour", "action": "join", "tour": tour}):
            slow.sendall(marion_server.raw_ws_frame(0x1, json.dumps(message).encode()))
        self.server.wait_until(lambda: metric(self.server, "marion_tour_viewers") == 1, 10,
                               "the slow viewer to join")
        width, height = 1280, 720
        jpegs = {}
        # Some 60 KB a unit: eight are more than the kernel holds unsent
        # (--tcp-unsent-bytes) with a window of 4 KiB.
        for step in range(8):
            id, jpeg = await self.present(presenter, step, width, height, quality=100)
            jpegs[id] = jpeg
        verbose(f"{metric(self.server, 'marion_h264_bytes_total')} bytes of H.264 sent")
        self.assertGreater(metric(self.server, "marion_tour_frames_skipped_total"), 0)
        self.assertGreater(metric(self.server, "marion_tour_keyframe_requests_total"), 0)

        # What it got, read at last: what it could not take as H.264 it got
        # as JPEG, and it started on the IDR of its join.
        received = marion_server.raw_ws_read_messages(slow, pending)
        frames = frames_of(received)
        self.assertGreater(len(frames), 1)
        codecs = [message["codec"] for message, _ in frames]
        self.assertEqual(codecs[0], "h264")
        verbose(f"the slow viewer got {' '.join(codecs)} of {len(jpegs)} frames")

        # Reading again (all the time now, as a client does), it is back on
        # H.264 within a second's frames (the same size: a new one would be
        # an IDR anyway).
        reader = ViewerReader(slow)
        try:
            for step in range(8, 40):
                id, jpegs[id] = await self.present(presenter, step, width, height, quality=100)
                if any(m["codec"] == "h264" for m, _ in frames_of(reader.read())):
                    break
            else:
                self.fail("the viewer that fell behind did not get H.264 again")
        finally:
            reader.stop()
        # Every unit it got, from first to last, decodes in order to its
        # frame's picture: no unit a predicted one needs was skipped.
        decoder = Decoder()
        for message, picture in frames + frames_of(reader.read()):
            if message["codec"] == "h264":
                self.check_unit(decoder, message, picture, jpegs[message["id"]], width, height)
            else:
                self.assertEqual(picture, jpegs[message["id"]])
        slow.close()


if __name__ == "__main__":
    marion_server.main()
