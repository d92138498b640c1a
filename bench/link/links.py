#!/usr/bin/python3
"""Input to picture through mobile links (bench/README.md, "Phones on mobile
links"): for each link profile (shaped_link.py) a marion-server serves on the
link's host end and headless Chromium on its phone end drags a finger
(drag.mjs) at phone and tablet sizes, with JPEG and with H.264, one after
another; one CSV row per run, and the table printed as markdown.

    sudo /usr/bin/python3 bench/link/links.py --server build/release/server/marion-server \\
        --out bench/link/links-llvmpipe.csv [--profiles lan,good-4g,poor-4g,3g] \\
        [--devices "iPhone 13,iPad Pro 11"] [--codecs jpeg,h264] [--seconds 10]

Extra server flags after --, e.g. -- --workers 2.
"""
import argparse
import csv
import json
import os
import pathlib
import subprocess
import sys
import time
import urllib.request

import shaped_link

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
PORT = 18480
FIELDS = ["profile", "rtt_ms", "mbit", "loss", "device", "codec", "decoder", "seconds",
          "input_median_ms", "input_p95_ms", "inputs_timed", "fps", "kbytes_per_s",
          "bytes_per_frame", "keyframes", "round_trip_ms", "server_ms", "scale", "pipeline",
          "sizes"]


def wait_ready(url, timeout=180):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"{url}/readyz", timeout=2) as answer:
                if answer.status == 200:
                    return
        except OSError:
            pass
        time.sleep(0.5)
    raise RuntimeError(f"{url} never became ready")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--profiles", default="lan,good-4g,poor-4g,3g")
    parser.add_argument("--devices", default="iPhone 13,iPad Pro 11")
    parser.add_argument("--codecs", default="jpeg,h264")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--queue-ms", type=float, default=100.0)
    parser.add_argument("server_args", nargs=argparse.REMAINDER)
    args = parser.parse_args()
    extra = args.server_args[1:] if args.server_args[:1] == ["--"] else args.server_args
    if os.geteuid() != 0:
        sys.exit("links.py: needs root (shaped_link.py)")
    rows = []
    for profile in args.profiles.split(","):
        with shaped_link.shaped_link(profile, args.queue_ms) as link:
            url = f"http://{link['host']}:{PORT}"
            server = subprocess.Popen(
                [args.server, "--host", link["host"], "--port", str(PORT), "--log-level", "warn",
                 "--web-root", str(ROOT / "web-client"), *extra],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            try:
                wait_ready(url)
                for device in args.devices.split(","):
                    for codec in args.codecs.split(","):
                        measured = subprocess.run(
                            ["ip", "netns", "exec", link["namespace"], "node",
                             str(HERE / "drag.mjs"), "--url", url, "--device", device,
                             "--codec", codec, "--seconds", str(args.seconds)],
                            capture_output=True, text=True, timeout=600)
                        if measured.returncode != 0:
                            raise RuntimeError(f"drag.mjs failed: {measured.stderr}")
                        result = json.loads(measured.stdout.strip().splitlines()[-1])
                        row = {"profile": profile, "rtt_ms": link["rtt_ms"],
                               "mbit": link["mbit"], "loss": link["loss"], **result,
                               "sizes": " ".join(f"{k}:{v}" for k, v in result["sizes"].items())}
                        rows.append(row)
                        print(json.dumps(row), file=sys.stderr)
            finally:
                server.terminate()
                server.wait(timeout=30)
    with open(args.out, "w", newline="") as out:
        writer = csv.DictWriter(out, FIELDS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    print("| link | device | codec | input p50 / p95 ms | round trip ms | server ms | fps | "
          "kB/s | bytes/frame | scale | in flight |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['profile']} | {r['device']} | {r['codec']} | "
              f"{r['input_median_ms']} / {r['input_p95_ms']} | {r['round_trip_ms']} | "
              f"{r['server_ms']} | {r['fps']} | {r['kbytes_per_s']} | {r['bytes_per_frame']} | "
              f"{r['scale']} | {r['pipeline']} |")


if __name__ == "__main__":
    main()
