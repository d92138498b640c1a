#!/usr/bin/python3
"""Plots marion-reprojection-study's CSVs: PSNR and SSIM of the warped frame
and of the frame left as it was, against the orbit angle and the dolly
factor, per cell (the default warp, JPEG source, mean over the views); and
the warp's time beside the render's.

    /usr/bin/python3 bench/reprojection/plot_reprojection.py OUT.png A.csv [B.csv ...]

Needs Debian's python3-matplotlib (deploy/install-deps.sh --bench).
"""

import csv
import sys
from collections import defaultdict
from statistics import mean, median

DEFAULT = {"variant": "default", "colour": "jpeg"}


def read(paths):
    """{(cell, motion): {offset: [rows]}} of the default warp's rows."""
    rows = defaultdict(lambda: defaultdict(list))
    for path in paths:
        with open(path, newline="") as f:
            for line, r in enumerate(csv.DictReader(f), start=2):
                try:
                    if all(r[k] == v for k, v in DEFAULT.items()):
                        rows[(r["cell"], r["motion"])][float(r["offset"])].append(
                            {k: float(r[k]) for k in ("psnr_db", "ssim", "still_psnr_db",
                                                      "still_ssim", "warp_ms", "render_ms",
                                                      "invented")})
                except (KeyError, ValueError) as e:
                    raise ValueError(f"{path}: line {line}: {e}") from e
    return rows


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plot_reprojection: error: /usr/bin/python3 cannot import matplotlib; "
              "install Debian's python3-matplotlib", file=sys.stderr)
        return 2
    try:
        rows = read(argv[2:])
    except (OSError, ValueError) as e:
        print(f"plot_reprojection: error: {e}", file=sys.stderr)
        return 2
    if not rows:
        print("plot_reprojection: error: no rows of the default warp", file=sys.stderr)
        return 2
    cells = sorted({cell for cell, _ in rows})
    figure, axes = plt.subplots(2, 3, figsize=(15, 8))
    for c, cell in enumerate(cells):
        colour = f"C{c}"
        for m, motion in enumerate(("orbit", "dolly")):
            series = rows.get((cell, motion))
            if not series:
                continue
            offsets = sorted(series)
            for a, (metric, still) in enumerate((("psnr_db", "still_psnr_db"),
                                                 ("ssim", "still_ssim"))):
                axis = axes[a][m]
                axis.plot(offsets, [mean(r[metric] for r in series[o]) for o in offsets],
                          "o-", color=colour, label=f"{cell}: warped")
                axis.plot(offsets, [mean(r[still] for r in series[o]) for o in offsets],
                          "x--", color=colour, label=f"{cell}: as it was")
                axis.set_xlabel("orbit, degrees" if motion == "orbit" else "dolly, x distance")
                axis.set_ylabel("PSNR, dB" if metric == "psnr_db" else "SSIM")
                axis.grid(True, alpha=0.3)
        everything = [r for motion in ("orbit", "dolly") for o in rows.get((cell, motion), {})
                      for r in rows[(cell, motion)][o]]
        axes[0][2].bar([2 * c, 2 * c + 1],
                       [median(r["warp_ms"] for r in everything),
                        median(r["render_ms"] for r in everything)],
                       color=[colour, "grey"])
        axes[1][2].plot(*zip(*sorted((o, mean(r["invented"] for r in rows[(cell, "orbit")][o]))
                                     for o in rows.get((cell, "orbit"), {}))),
                        "o-", color=colour, label=cell)
    axes[0][2].set_xticks(range(2 * len(cells)),
                          [f"{cell}\n{what}" for cell in cells for what in ("warp", "render")])
    axes[0][2].set_ylabel("median ms")
    axes[1][2].set_xlabel("orbit, degrees")
    axes[1][2].set_ylabel("share invented")
    axes[0][0].legend(fontsize="small")
    axes[1][2].legend(fontsize="small")
    figure.suptitle("Reprojection: warped against exact frames (marion-reprojection-study)")
    figure.tight_layout()
    figure.savefig(argv[1], dpi=90)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
