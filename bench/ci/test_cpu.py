#!/usr/bin/python3
"""What each test of a ctest preset costs in CPU (bench/README.md, "The CI
run's CPU"): runs the preset's tests one at a time, each as ctest would
(command, environment, working folder), and writes per test the CPU of its
process tree (user + system, of the children waited for), the machine's
busy CPU over it (/proc/stat: counts what a test leaves behind too, such
as Chromium's helpers), its wall time and exit code. Run it with nothing
else busy; the preset's tree must be built.

    /usr/bin/python3 bench/ci/test_cpu.py --preset release --out /tmp/release-cpu.csv \
        [--regex 'server\\.']
"""
import argparse
import csv
import json
import os
import re
import pathlib
import resource
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent.parent


def machine_busy_s():
    fields = [int(v) for v in pathlib.Path("/proc/stat").read_text().split("\n")[0].split()[1:]]
    idle = fields[3] + fields[4]  # idle, iowait
    return (sum(fields) - idle) / os.sysconf("SC_CLK_TCK")


def tests_of(preset):
    listing = subprocess.run(["ctest", "--preset", preset, "--show-only=json-v1"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout
    for test in json.loads(listing)["tests"]:
        properties = {p["name"]: p["value"] for p in test.get("properties", [])}
        env = dict(os.environ)
        env.update(item.partition("=")[::2] for item in properties.get("ENVIRONMENT", []))
        yield test["name"], test["command"], env, properties.get("WORKING_DIRECTORY", ROOT)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", required=True)
    parser.add_argument("--out", type=pathlib.Path, required=True)
    parser.add_argument("--regex", default="", help="only the tests whose names match (ctest -R)")
    args = parser.parse_args()
    rows = []
    for name, command, env, folder in tests_of(args.preset):
        if not re.search(args.regex, name):
            continue
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        busy = machine_busy_s()
        start = time.monotonic()
        result = subprocess.run(command, cwd=folder, env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        wall = time.monotonic() - start
        busy = machine_busy_s() - busy
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        rows.append({"test": name, "cpu_s": round(cpu, 2), "machine_cpu_s": round(busy, 2),
                     "wall_s": round(wall, 2), "exit": result.returncode})
        print(f"{cpu:8.1f} {busy:8.1f} {wall:8.1f} {result.returncode:3} {name}", flush=True)
    with open(args.out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["test"])
        writer.writeheader()
        writer.writerows(rows)
    print(f"{len(rows)} tests: {sum(r['cpu_s'] for r in rows):.0f} s of CPU in their processes, "
          f"{sum(r['machine_cpu_s'] for r in rows):.0f} s on the machine, "
          f"{sum(r['wall_s'] for r in rows):.0f} s of wall", file=sys.stderr)


if __name__ == "__main__":
    main()
