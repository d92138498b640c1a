#!/usr/bin/python3
"""Plots marion-reprojection-study's CSVs: PSNR and SSIM of the warped frame
(mesh and splat, JPEG source, mean over the views) and of the frame left as
it was, against the orbit angle and the dolly factor, per cell; the warps'
times beside the render's, and the share they invented.

    /usr/bin/python3 bench/reprojection/plot_reprojection.py OUT.png A.csv [B.csv ...]

Needs Debian's python3-matplotlib (deploy/install-deps.sh --bench).
"""

import csv
import sys
from collections import defaultdict
from statistics import mean, median

METHODS = ("mesh", "splat")


def read(paths):
    """{(cell, method, motion): {offset: [rows]}} of each method's rows
    (JPEG source, the defaults)."""
    rows = defaultdict(lambda: defaultdict(list))
    for path in paths:
        with open(path, newline="") as f:
            for line, r in enumerate(csv.DictReader(f), start=2):
                try:
                    if r["variant"] in METHODS and r["colour"] == "jpeg":
                        rows[(r["cell"], r["variant"], r["motion"])][float(r["offset"])].append(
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
        print("plot_reprojection: error: no rows of the mesh or splat warps", file=sys.stderr)
        return 2
    cells = sorted({cell for cell, _, _ in rows})
    figure, axes = plt.subplots(2, 3, figsize=(15, 8))
    bars, labels = [], []
    for c, cell in enumerate(cells):
        colour = f"C{c}"
        for method, style in zip(METHODS, ("o-", "s:")):
            for m, motion in enumerate(("orbit", "dolly")):
                series = rows.get((cell, method, motion))
                if not series:
                    continue
                offsets = sorted(series)
                for a, (metric, still) in enumerate((("psnr_db", "still_psnr_db"),
                                                     ("ssim", "still_ssim"))):
                    axis = axes[a][m]
                    axis.plot(offsets, [mean(r[metric] for r in series[o]) for o in offsets],
                              style, color=colour, label=f"{cell}: {method}")
                    if method == METHODS[0]:
                        axis.plot(offsets, [mean(r[still] for r in series[o]) for o in offsets],
                                  "x--", color=colour, alpha=0.6, label=f"{cell}: as it was")
                    axis.set_xlabel("orbit, degrees" if motion == "orbit" else "dolly, x distance")
                    axis.set_ylabel("PSNR, dB" if metric == "psnr_db" else "SSIM")
                    axis.grid(True, alpha=0.3)
            everything = [r for motion in ("orbit", "dolly")
                          for series in [rows.get((cell, method, motion), {})]
                          for o in series for r in series[o]]
            if everything:
                bars.append((median(r["warp_ms"] for r in everything), colour))
                labels.append(f"{cell}\n{method}")
            orbit = rows.get((cell, method, "orbit"), {})
            if orbit:
                axes[1][2].plot(*zip(*sorted((o, mean(r["invented"] for r in orbit[o]))
                                             for o in orbit)),
                                style, color=colour, label=f"{cell}: {method}")
        renders = [r["render_ms"] for (name, _, _), series in rows.items() if name == cell
                   for o in series for r in series[o]]
        bars.append((median(renders), "grey"))
        labels.append(f"{cell}\nrender")
    axes[0][2].bar(range(len(bars)), [b for b, _ in bars], color=[c for _, c in bars])
    axes[0][2].set_xticks(range(len(bars)), labels)
    axes[0][2].set_ylabel("median ms (warp, or render)")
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
