#!/usr/bin/python3
"""Plots marion-quality-study's CSV: error (PSNR and SSIM) against frame time,
one panel per knob, the presets marked on every panel.

    /usr/bin/python3 bench/quality/plot_quality.py DIR/quality.csv DIR/quality.png

Needs Debian's python3-matplotlib (deploy/install-deps.sh --bench).
"""

import csv
import sys
from collections import defaultdict


def main(argv):
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plot_quality: error: /usr/bin/python3 cannot import matplotlib; "
              "install Debian's python3-matplotlib", file=sys.stderr)
        return 2
    rows = defaultdict(list)
    try:
        with open(argv[1], newline="") as f:
            for line, r in enumerate(csv.DictReader(f), start=2):
                try:
                    rows[r["knob"]].append((r["value"], float(r["frame_ms"]),
                                            float(r["psnr_db"]), float(r["ssim"])))
                except (KeyError, ValueError) as e:
                    print(f"plot_quality: error: {argv[1]}: line {line}: {e}", file=sys.stderr)
                    return 2
    except OSError as e:
        print(f"plot_quality: error: {e}", file=sys.stderr)
        return 2
    presets = rows.pop("preset", [])
    knobs = list(rows)
    if not knobs:
        print(f"plot_quality: error: {argv[1]} has no knob rows", file=sys.stderr)
        return 2
    fig, axes = plt.subplots(2, len(knobs), figsize=(3.2 * len(knobs), 6.0), squeeze=False)
    for column, knob in enumerate(knobs):
        points = rows[knob]  # in the order the study lowered the knob
        for row, (index, label) in enumerate(((2, "PSNR (dB)"), (3, "SSIM"))):
            ax = axes[row][column]
            # 99 dB stands for identical images; show it at the top of the axis.
            ys = [min(p[index], 60.0) if index == 2 else p[index] for p in points]
            ax.plot([p[1] for p in points], ys, "o-", color="#2c6e9b")
            for p, y in zip(points, ys):
                ax.annotate(p[0], (p[1], y), textcoords="offset points", xytext=(3, 3),
                            fontsize=7)
            for name, ms, psnr, ssim in presets:
                y = min(psnr, 60.0) if index == 2 else ssim
                ax.plot([ms], [y], "s", color="#c0504d", markersize=5)
                ax.annotate(name, (ms, y), textcoords="offset points", xytext=(3, -9),
                            fontsize=7, color="#c0504d")
            ax.grid(True, alpha=0.3)
            if row == 0:
                ax.set_title(knob, fontsize=9)
            if row == 1:
                ax.set_xlabel("frame time (ms)", fontsize=8)
            if column == 0:
                ax.set_ylabel(label, fontsize=8)
            ax.tick_params(labelsize=7)
    fig.suptitle("Marion quality study: error against frame time per knob "
                 "(red squares: presets)", fontsize=10)
    fig.tight_layout()
    fig.savefig(argv[2], dpi=110)
    print(f"plot_quality: wrote {argv[2]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
