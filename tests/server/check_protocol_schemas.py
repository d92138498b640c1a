#!/usr/bin/python3
"""Checks docs/protocol/*.schema.json without a server: each is a valid draft
2020-12 schema, every JSON example in docs/protocol.md validates against the
schema of its type, and messages the protocol forbids are rejected, so that the
server tests' schema checks cannot pass by accident.

    /usr/bin/python3 tests/server/check_protocol_schemas.py
"""
import json
import pathlib
import re
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from marion_server import ROOT, schema_errors  # noqa: E402  (loads and checks the schemas)

FRAME = {"type": "frame", "id": 7, "width": 640, "height": 360, "worker": 0, "device": "gpu",
         "queue_ms": 0.4, "render_ms": 41.2, "encode_ms": 2.1, "bytes": 31337, "codec": "jpeg",
         "keyframe": True}
RENDER = {"type": "render", "id": 7, "width": 640, "height": 360}


def with_(message, **changes):
    changed = dict(message, **changes)
    return {k: v for k, v in changed.items() if v is not ...}


INVALID = [
    ("frame without bytes", "frame", with_(FRAME, bytes=...)),
    ("frame with a string id", "frame", with_(FRAME, id="7")),
    ("frame with id 2^53", "frame", with_(FRAME, id=2 ** 53)),
    ("frame with a negative time", "frame", with_(FRAME, render_ms=-1)),
    ("frame with a stray field", "frame", with_(FRAME, render_time=3)),
    ("frame of width 0", "frame", with_(FRAME, width=0)),
    ("dropped without replaced_by", "dropped", {"type": "dropped", "id": 6}),
    ("error with an unknown code", "error",
     {"type": "error", "id": 1, "code": "oops", "message": "m"}),
    ("error without an id", "error", {"type": "error", "code": "bad_json", "message": "m"}),
    ("error with an empty message", "error",
     {"type": "error", "id": None, "code": "bad_json", "message": ""}),
    ("render without height", "render", with_(RENDER, height=...)),
    ("render with quality 0", "render", with_(RENDER, quality=0)),
    ("render with a non-integral id", "render", with_(RENDER, id=1.5)),
    ("render with an unknown preset", "render", with_(RENDER, preset="ultra")),
    ("render with fov 179", "render",
     with_(RENDER, camera={"eye": [0, 0, 1], "target": [0, 0, 0], "fov_deg": 179})),
    ("render with an eye of 2 numbers", "render",
     with_(RENDER, camera={"eye": [0, 1], "target": [0, 0, 0]})),
    ("render with a camera without target", "render", with_(RENDER, camera={"eye": [0, 0, 1]})),
    ("render with a bad colour", "render", with_(RENDER, params={"a.colour": "#12345"})),
    ("render with params not an object", "render", with_(RENDER, params=[1])),
    ("hello of another type", "hello", {"type": "helo"}),
    ("frame with an unknown cache answer", "frame", with_(FRAME, cache="maybe")),
    ("frame of an unknown codec", "frame", with_(FRAME, codec="vp9")),
    ("frame without its codec", "frame", with_(FRAME, codec=...)),
    ("frame with a keyframe that is not a boolean", "frame", with_(FRAME, keyframe=1)),
    ("render of an unknown codec", "render", with_(RENDER, codec="png")),
    ("hello with codecs not a list", "hello", {"type": "hello", "codecs": "h264"}),
    ("hello with an empty codec name", "hello", {"type": "hello", "codecs": [""]}),
    ("render of a story without t", "render", with_(RENDER, story="tour")),
    ("render of t without a story", "render", with_(RENDER, t=1.0)),
    ("render of a view and a story", "render", with_(RENDER, view="a", story="b", t=0)),
    ("render of a draft story without steps", "render", with_(RENDER, story={}, t=0)),
    ("render of a draft story with no step", "render", with_(RENDER, story={"steps": []}, t=0)),
    ("render of a draft story with a bad easing", "render",
     with_(RENDER, story={"steps": [{"preset": "a", "easing": "bouncy"}]}, t=0)),
    ("tour join without an id", "tour-request", {"type": "tour", "action": "join"}),
    ("tour request of another action", "tour-request", {"type": "tour", "action": "dance"}),
    ("tour start with a short key", "tour-request",
     {"type": "tour", "action": "start", "key": "0123456789abcdef"}),
    ("tour waiting without time", "tour",
     {"type": "tour", "action": "waiting", "tour": "0123456789abcdef", "grace_s": 0}),
    ("tour answer with a short id", "tour",
     {"type": "tour", "action": "joined", "tour": "abc", "viewers": 1}),
    ("views without stories", "views", {"type": "views", "view_presets": []}),
    ("welcome preset without a camera", "views",
     {"type": "views", "view_presets": [{"name": "a", "parameters": {}}], "stories": []}),
]

VALID = [
    ("render with unknown fields", "render", with_(RENDER, future={"x": 1})),
    ("render with both colour forms", "render",
     with_(RENDER, params={"a.colour": "#88aacc", "b.colour": [0, 0.5, 1], "c.visible": True})),
    ("render of a story frame", "render", with_(RENDER, story="tour", t=2.5)),
    ("render of a draft story frame", "render",
     with_(RENDER, story={"steps": [{"preset": "a", "hold": 1},
                                    {"preset": "b", "transition": 2, "easing": "linear"}]},
           t=1.5)),
    ("frame of a tour, from the cache", "frame", with_(FRAME, cache="hit", tour="0123456789abcdef")),
    ("an H.264 frame, predicted", "frame", with_(FRAME, codec="h264", keyframe=False)),
    ("hello naming codecs unknown here", "hello", {"type": "hello", "codecs": ["av1", "h264"]}),
    ("render as a JPEG asking for a keyframe", "render",
     with_(RENDER, codec="jpeg", keyframe=True)),
    ("tour left when watching none", "tour", {"type": "tour", "action": "left", "tour": None}),
    ("a start refused for an id in use", "error",
     {"type": "error", "id": None, "code": "tour_taken", "message": "presented elsewhere"}),
    ("a start refused for a key not the id's", "error",
     {"type": "error", "id": None, "code": "bad_key", "message": "not the key of this tour"}),
    ("tour resumed", "tour",
     {"type": "tour", "action": "resumed", "tour": "0123456789abcdef", "viewers": 2}),
    ("error with a null id", "error",
     {"type": "error", "id": None, "code": "bad_json", "message": "not JSON"}),
]


def main():
    failures = []
    text = (ROOT / "docs/protocol.md").read_text()
    examples = [json.loads(block) for block in re.findall(r"```json\n(.*?)```", text, re.S)]
    if len(examples) < 6:
        failures.append(f"only {len(examples)} JSON examples in docs/protocol.md")
    seen = set()
    for example in examples:
        seen.add(example["type"])
        kind = example["type"]
        if kind == "tour" and example.get("action") in ("start", "join", "leave"):
            kind = "tour-request"  # the client's tour message shares the type
        errors = schema_errors(example, kind)
        print(f"docs/protocol.md {example['type']} example: {'valid' if not errors else errors}")
        if errors:
            failures.append(f"the {example['type']} example in docs/protocol.md: {errors}")
    missing = {"hello", "welcome", "render", "frame", "dropped", "error", "views", "tour"} - seen
    if missing:
        failures.append(f"docs/protocol.md has no example of {sorted(missing)}")
    for name, kind, message in VALID:
        errors = schema_errors(message, kind)
        print(f"{name}: {'valid' if not errors else errors}")
        if errors:
            failures.append(f"{name}: rejected: {errors}")
    for name, kind, message in INVALID:
        errors = schema_errors(message, kind)
        print(f"{name}: {'invalid' if errors else 'valid'}")
        if not errors:
            failures.append(f"{name}: accepted")
    if failures:
        print("\n".join(failures), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
