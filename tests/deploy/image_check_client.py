#!/usr/bin/python3
"""The WebSocket side of tests/deploy/image_check.sh: renders one frame from
the container over ws://127.0.0.1:PORT/ws (every message validated against
docs/protocol/, the JPEG decoded and its size checked), then, given a stop
command after `--`, keeps the connection open while that command stops the
container and checks that the server closed it with 1001 (going away).

    /usr/bin/python3 tests/deploy/image_check_client.py --port 8080 [-- podman stop NAME]
"""
import argparse
import asyncio
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "server"))
from marion_server import Client  # noqa: E402 (the harness of tests/server)


async def check(port, width, height, stop):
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
    parser.add_argument("stop", nargs="*", help="after --: the command that stops the container")
    args = parser.parse_args()
    try:
        asyncio.run(check(args.port, args.width, args.height, args.stop))
    except Exception as error:  # a failed check, or the connection's own error
        print(f"image_check_client: {type(error).__name__}: {error}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
