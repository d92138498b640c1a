#!/usr/bin/python3
"""WebSocket conformance (RFC 6455) of marion-server's configuration: a
client frame with a reserved bit, an unknown opcode, a fragmented or
oversized control frame, no mask, a continuation with nothing to continue,
a close code no endpoint may send, or text that is not UTF-8 gets the close
code the RFC requires (1002 protocol error, 1007 invalid payload), and the
server renders on for everyone else. Beast does the checking; this holds our
settings (no compression negotiated, no auto-fragmenting) to it.

    /usr/bin/python3 tests/server/test_conformance.py --server build/release/server/marion-server
"""
import os
import struct

import marion_server
from marion_server import ServerTestCase, raw_ws_connect, raw_ws_read_close


def frame(opcode, payload=b"", fin=True, rsv=0, mask=True, length=None):
    """One client frame, with every bit under the test's control."""
    first = (0x80 if fin else 0) | (rsv << 4) | opcode
    size = len(payload) if length is None else length
    if size < 126:
        header = bytes([first, (0x80 if mask else 0) | size])
    elif size < 65536:
        header = bytes([first, (0x80 if mask else 0) | 126]) + struct.pack("!H", size)
    else:
        header = bytes([first, (0x80 if mask else 0) | 127]) + struct.pack("!Q", size)
    if not mask:
        return header + payload
    key = os.urandom(4)
    return header + key + bytes(b ^ key[i % 4] for i, b in enumerate(payload))


def close_payload(code, reason=b""):
    return struct.pack("!H", code) + reason


# (what, bytes sent after the handshake, the close code required)
VIOLATIONS = [
    ("RSV1 set without an extension", frame(0x1, b'{"type":"hello"}', rsv=0b100), 1002),
    ("RSV2 set", frame(0x1, b'{"type":"hello"}', rsv=0b010), 1002),
    ("RSV3 set", frame(0x2, b"x", rsv=0b001), 1002),
    ("reserved data opcode 0x3", frame(0x3, b"x"), 1002),
    ("reserved control opcode 0xB", frame(0xB, b""), 1002),
    ("fragmented ping", frame(0x9, b"ping", fin=False), 1002),
    ("ping of 126 bytes", frame(0x9, b"p" * 126), 1002),
    ("unmasked client frame", frame(0x1, b'{"type":"hello"}', mask=False), 1002),
    ("continuation with nothing to continue", frame(0x0, b"tail"), 1002),
    ("a new text message inside a fragmented one",
     frame(0x1, b'{"type":', fin=False) + frame(0x1, b'"hello"}'), 1002),
    ("close code 1005 (reserved: never sent)", frame(0x8, close_payload(1005)), 1002),
    ("close code 1006 (reserved: never sent)", frame(0x8, close_payload(1006)), 1002),
    ("close code 999 (below the range)", frame(0x8, close_payload(999)), 1002),
    ("close code 1016 (unassigned protocol range)", frame(0x8, close_payload(1016)), 1002),
    ("close code 2999 (unassigned protocol range)", frame(0x8, close_payload(2999)), 1002),
    ("close frame with a 1-byte payload", frame(0x8, b"\x03"), 1002),
    ("text that is not UTF-8", frame(0x1, b'{"type":"hello","x":"\xc3\x28"}'), 1007),
    ("text with a surrogate encoded in UTF-8", frame(0x1, b'"\xed\xa0\x80"'), 1007),
    ("text fragmented inside a UTF-8 sequence, then invalid",
     frame(0x1, b'"\xe2\x82', fin=False) + frame(0x0, b'\x28"'), 1007),
    # The RFC fails the connection for it (§8.1) without naming the code:
    # Beast says 1002, and 1007 would do as well.
    ("close reason that is not UTF-8", frame(0x8, close_payload(1000, b"\xff\xfe")),
     (1002, 1007)),
]
# Codes from 5000 up are not assigned by the RFC, which says nothing of how
# to answer them (Autobahn's 7.13 cases are informational); Beast echoes them.


class Conformance(ServerTestCase):
    def test_each_violation_gets_its_close_code_and_the_server_renders_on(self):
        for what, data, expected in VIOLATIONS:
            with self.subTest(what):
                sock, pending = raw_ws_connect(self.server.host, self.server.port)
                try:
                    sock.sendall(data)
                    code, reason, _ = raw_ws_read_close(sock, pending, 30)
                finally:
                    sock.close()
                allowed = expected if isinstance(expected, tuple) else (expected,)
                self.assertIn(code, allowed, f"{what}: closed with {code} ({reason!r})")
        self.assertEqual(self.server.http("GET", "/healthz")[0], 200)

    async def test_valid_edge_cases_are_accepted(self):
        # A text message in three fragments with a ping between them, and a
        # close with a valid code: all fine.
        sock, pending = raw_ws_connect(self.server.host, self.server.port)
        try:
            sock.sendall(frame(0x1, b'{"type":', fin=False) + frame(0x9, b"between")
                         + frame(0x0, b'"hel', fin=False) + frame(0x0, b'lo"}'))
            sock.sendall(frame(0x8, close_payload(1000, b"bye")))
            code, _, frames = raw_ws_read_close(sock, pending, 30)
        finally:
            sock.close()
        self.assertEqual(code, 1000)
        self.assertGreaterEqual(frames, 2)  # the pong and the welcome came first
        # And a normal client still renders.
        client = await self.connect()
        await client.frame(self.next_id())


if __name__ == "__main__":
    marion_server.main()
