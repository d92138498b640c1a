#!/usr/bin/python3
"""Summarises a side_by_side.sh run: per case the median over rounds of
each side, and after/before, as a Markdown table on stdout."""
import csv
import glob
import json
import os
import statistics
import sys


def cell_times(path):
    """{case: real time in ms} from marion-cell-bench's JSON output."""
    times = {}
    with open(path) as f:
        for run in json.load(f)["benchmarks"]:
            scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[run["time_unit"]]
            name = run["name"].removeprefix("BM_CellFrame/").removesuffix("/real_time")
            times[name] = float(run["real_time"]) * scale
    return times


def load_points(path):
    """{(size, clients): (fps, e2e p50 ms)} from load.py's CSV."""
    with open(path) as f:
        return {(r["size"], int(r["clients"])): (float(r["fps"]), float(r["e2e_p50_ms"]))
                for r in csv.DictReader(f)}


def median_by_key(dicts):
    keys = set().union(*dicts)
    return {k: statistics.median(d[k] for d in dicts if k in d) for k in keys}


def main(out):
    sides = {}
    for side in ("before", "after"):
        cells = [cell_times(p) for p in sorted(glob.glob(os.path.join(out, f"cell-{side}-*.json")))]
        loads = [load_points(p) for p in sorted(glob.glob(os.path.join(out, f"load-{side}-*.csv")))]
        if not cells or not loads:
            sys.exit(f"summarise.py: no {side} results in {out}")
        fps = median_by_key([{k: v[0] for k, v in d.items()} for d in loads])
        p50 = median_by_key([{k: v[1] for k, v in d.items()} for d in loads])
        sides[side] = (median_by_key(cells), fps, p50, len(cells))
    before, after = sides["before"], sides["after"]
    print(f"Medians of {before[3]} round(s) per side, alternated.\n")
    print("| cell frame | before ms | after ms | after/before |")
    print("|---|---:|---:|---:|")
    for case in sorted(before[0]):
        b, a = before[0][case], after[0].get(case, float("nan"))
        print(f"| {case} | {b:.1f} | {a:.1f} | {a / b:.3f} |")
    print("\n| server load | before frames/s | after frames/s | after/before | "
          "before p50 ms | after p50 ms | after/before |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for key in sorted(before[1]):
        bf, af = before[1][key], after[1].get(key, float("nan"))
        bp, ap = before[2][key], after[2].get(key, float("nan"))
        print(f"| {key[0]}, {key[1]} client(s) | {bf:.2f} | {af:.2f} | {af / bf:.3f} | "
              f"{bp:.1f} | {ap:.1f} | {ap / bp:.3f} |")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: summarise.py OUT_DIR")
    main(sys.argv[1])
