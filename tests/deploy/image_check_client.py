#!/usr/bin/python3
"""The WebSocket side of tests/deploy/image_check.sh: renders one frame from
the container over ws://127.0.0.1:PORT/ws (every message validated against
docs/protocol/, the JPEG decoded and its size checked), then, given a stop
command after `--`, keeps the connection open while that command stops the
container and checks that the server closed it with 1001 (going away).
With --author-token it first saves two views and a story through
/api/views and /api/stories and renders the story to an MP4 with a render job
(the image's ffmpeg), checking the video's frame count with the host's ffprobe.

    /usr/bin/python3 tests/deploy/image_check_client.py --port 8080 \
        [--author-token TOKEN] [-- podman stop NAME]
"""
import argparse
import asyncio
import http.client
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "server"))
import marion_server  # noqa: E402 (the harness of tests/server)
from marion_server import Client, authored, request  # noqa: E402

VIEWS = [marion_server.OVERVIEW_VIEW, marion_server.NUCLEUS_VIEW]
# 1.2 s at 10 frames/s: 13 frames.
STORY = {"name": "image-check", "steps": [{"preset": "overview", "hold": 0.2},
                                          {"preset": "nucleus", "transition": 1.0}]}
STORY_FRAMES = 13


def call(port, method, path, token, body=None):
    """(status, JSON or raw bytes) of one authored request."""
    def send(method, path, headers, body):
        return request(http.client.HTTPConnection("127.0.0.1", port, timeout=30),
                       method, path, headers, body)
    status, _, answer = authored(send, method, path, token, body)
    return status, answer


def render_job(port, token, timeout=300):
    """Saves VIEWS and STORY, renders the story at 160x90 and 10 frames/s,
    and checks the MP4."""
    for item, kind in [(view, "views") for view in VIEWS] + [(STORY, "stories")]:
        status, answer = call(port, "PUT", f"/api/{kind}/{item['name']}", token, item)
        if status not in (200, 201):
            raise AssertionError(f"PUT /api/{kind}/{item['name']}: {status} {answer!r}")
    status, job = call(port, "POST", "/api/render-jobs", token,
                       {"story": STORY["name"], "width": 160, "height": 90, "fps": 10})
    if status != 202:
        raise AssertionError(f"POST /api/render-jobs: {status} {job!r}")
    deadline = time.monotonic() + timeout
    while True:
        status, state = call(port, "GET", f"/api/render-jobs/{job['id']}", token)
        if status != 200:
            raise AssertionError(f"GET /api/render-jobs/{job['id']}: {status} {state!r}")
        if state["state"] == "failed":
            raise AssertionError(f"the render job failed: {state.get('error')}")
        if state["state"] == "done":
            break
        if time.monotonic() > deadline:
            raise AssertionError(f"the render job is still {state['state']} after {timeout} s")
        time.sleep(0.5)
    status, video = call(port, "GET", f"/api/render-jobs/{job['id']}/video", token)
    if status != 200 or video[4:8] != b"ftyp":
        raise AssertionError(f"GET /api/render-jobs/{job['id']}/video: {status}, "
                             f"not an MP4 ({video[:16]!r})")
    frames = "not counted (no ffprobe here)"
    if shutil.which("ffprobe"):
        with tempfile.NamedTemporaryFile(suffix=".mp4") as out:
            out.write(video)
            out.flush()
            counted = int(subprocess.run(
                ["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
                 "-show_entries", "stream=nb_read_frames", "-of", "csv=p=0", out.name],
                capture_output=True, text=True, check=True).stdout.strip())
        if counted != STORY_FRAMES:
            raise AssertionError(f"the MP4 has {counted} frames, not {STORY_FRAMES}")
        frames = f"{counted} frames"
    print(f"render job: story {STORY['name']!r} to an MP4 of {len(video)} bytes, {frames}, "
          f"at {state['render_fps']:.1f} frames/s", flush=True)


async def check(port, width, height, token, stop):
    if token:
        render_job(port, token)
    client = await Client.connect(f"ws://127.0.0.1:{port}/ws")
    welcome = await client.hello()
    _, _, jpeg = await client.frame(1, width, height)
    if jpeg[:3] != b"\xff\xd8\xff":
        raise AssertionError(f"the frame is not a JPEG: {jpeg[:16]!r}")
    print(f"frame: {width}x{height} JPEG of {len(jpeg)} bytes "
          f"(dataset {welcome['dataset']['name']})", flush=True)
    if not stop:
        await client.close()
        return
    stopper = await asyncio.create_subprocess_exec(*stop, stdout=asyncio.subprocess.DEVNULL,
                                                   stderr=asyncio.subprocess.PIPE)
    code, reason, _ = await client.wait_closed(timeout=60)
    _, errors = await stopper.communicate()
    if stopper.returncode != 0:
        raise AssertionError(f"{' '.join(stop)} exited with {stopper.returncode}: "
                             f"{errors.decode(errors='replace')}")
    if code != 1001:
        raise AssertionError(f"the open WebSocket was closed with {code} {reason!r}, not 1001")
    print(f"the open WebSocket was closed with 1001 ({reason!r})", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=180)
    parser.add_argument("--author-token", help="the container's MARION_AUTHOR_TOKEN: "
                        "also run a render job")
    parser.add_argument("stop", nargs="*", help="after --: the command that stops the container")
    args = parser.parse_args()
    try:
        asyncio.run(check(args.port, args.width, args.height, args.author_token, args.stop))
    except Exception as error:  # a failed check, or the connection's own error
        print(f"image_check_client: {type(error).__name__}: {error}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
