#!/usr/bin/python3
"""Reads marion-codec-study CSVs and prints, per frame size, H.264's bytes
and encode time at the PSNR of JPEG at several qualities (interpolated along
each rate-factor curve, log bytes against dB), for the drag's predicted
frames and for the resting frame; with matplotlib, draws bytes against PSNR.

    /usr/bin/python3 bench/codec/plot_codec.py [--plot OUT.png] bench/codec/results/*.csv
"""
import argparse
import csv
import math
import sys
from collections import defaultdict


def read(paths):
    rows = []
    for path in paths:
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                for key in ("width", "height", "setting", "frames"):
                    row[key] = int(row[key])
                for key in ("bytes", "encode_ms", "psnr_db", "ssim"):
                    row[key] = float(row[key])
                rows.append(row)
    return rows


def at_psnr(curve, psnr, key):
    """`key` of a curve [(psnr, row)] at `psnr`, interpolated (log for
    bytes); None outside the curve."""
    curve = sorted(curve)
    for (p0, r0), (p1, r1) in zip(curve, curve[1:]):
        if p0 <= psnr <= p1 and p1 > p0:
            t = (psnr - p0) / (p1 - p0)
            if key == "bytes":
                return math.exp(math.log(r0[key]) + t * (math.log(r1[key]) - math.log(r0[key])))
            return r0[key] + t * (r1[key] - r0[key])
    return None


def fmt(value, digits=0):
    return "–" if value is None else f"{value:.{digits}f}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plot")
    parser.add_argument("csv", nargs="+")
    args = parser.parse_args()
    rows = read(args.csv)
    sizes = sorted({(r["width"], r["height"]) for r in rows})
    presets = sorted({r["preset"] for r in rows if r["codec"] == "h264"},
                     key=["ultrafast", "superfast", "veryfast", "faster", "fast", "medium"].index)
    print("| size | JPEG q | JPEG dB / KB / ms | " +
          " | ".join(f"H.264 {p}: KB (x JPEG) / ms" for p in presets) + " |")
    print("|---|---:|---:|" + "---:|" * len(presets))
    for size in sizes:
        here = [r for r in rows if (r["width"], r["height"]) == size]
        for kind, jpeg_kind, label in (("p", "jpeg", "drag"), ("rest_p", "rest_jpeg", "rest")):
            jpegs = {r["setting"]: r for r in here if r["kind"] == jpeg_kind}
            for q in (50, 75, 85, 90):
                if q not in jpegs:
                    continue
                j = jpegs[q]
                cells = []
                for preset in presets:
                    curve = [(r["psnr_db"], r) for r in here
                             if r["codec"] == "h264" and r["preset"] == preset and r["kind"] == kind]
                    if not curve:
                        cells.append("")
                        continue
                    b = at_psnr(curve, j["psnr_db"], "bytes")
                    ms = at_psnr(curve, j["psnr_db"], "encode_ms")
                    ratio = None if b is None else b / j["bytes"]
                    cells.append(f"{fmt(b and b / 1000, 1)} ({fmt(ratio, 2)}) / {fmt(ms, 1)}")
                print(f"| {size[0]}x{size[1]} {label} | {q} | {j['psnr_db']:.1f} / "
                      f"{j['bytes'] / 1000:.1f} / {j['encode_ms']:.1f} | " + " | ".join(cells) + " |")
        # The resting frame as an IDR, at the JPEG's PSNR (q90), veryfast.
        jpegs = {r["setting"]: r for r in here if r["kind"] == "rest_jpeg"}
        idr = [(r["psnr_db"], r) for r in here if r["kind"] == "rest_idr" and r["preset"] == "veryfast"]
        if 90 in jpegs and idr:
            j = jpegs[90]
            b = at_psnr(idr, j["psnr_db"], "bytes")
            print(f"| {size[0]}x{size[1]} rest as IDR | 90 | {j['psnr_db']:.1f} / "
                  f"{j['bytes'] / 1000:.1f} / {j['encode_ms']:.1f} | veryfast: {fmt(b and b / 1000, 1)} "
                  f"({fmt(b and b / j['bytes'], 2)}) / {fmt(at_psnr(idr, j['psnr_db'], 'encode_ms'), 1)} |")
    if not args.plot:
        return
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        sys.exit("plot_codec.py: --plot needs python3-matplotlib (deploy/install-deps.sh --bench)")
    figure, axes = plt.subplots(1, len(sizes), figsize=(5 * len(sizes), 4), squeeze=False)
    for axis, size in zip(axes[0], sizes):
        here = [r for r in rows if (r["width"], r["height"]) == size]
        series = defaultdict(list)
        for r in here:
            if r["kind"] in ("jpeg", "p"):
                name = "JPEG" if r["codec"] == "jpeg" else f"H.264 {r['preset']}"
                series[name].append((r["bytes"] / 1000, r["psnr_db"]))
        for name, points in sorted(series.items()):
            points.sort()
            axis.plot([p[0] for p in points], [p[1] for p in points], marker="o", ms=3, label=name)
        axis.set_xscale("log")
        axis.set_title(f"{size[0]}x{size[1]}, a drag's frames")
        axis.set_xlabel("KB per frame")
        axis.set_ylabel("PSNR against the render (dB)")
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(args.plot, dpi=110)


if __name__ == "__main__":
    main()
