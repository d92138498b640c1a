#!/usr/bin/python3
"""Plots marion-balancer-sim's CSV: p95 latency against throughput per policy
(the offered-load sweep), and utilisation per GPU per policy at the main
point.

    /usr/bin/python3 bench/balancer/plot_simulation.py bench/balancer/sim-llvmpipe.csv \
        --out bench/balancer/sim-llvmpipe.png

Needs Debian's matplotlib (/usr/bin/python3, not another python3 on PATH).
"""
import argparse
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLOURS = {"cost": "tab:blue", "least-queue": "tab:orange", "round-robin": "tab:red"}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("csv", help="marion-balancer-sim --out file")
    parser.add_argument("--out", required=True, help="PNG to write")
    parser.add_argument("--title", default="", help="a line above the plots")
    args = parser.parse_args()
    with open(args.csv, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{args.csv}: no rows")
    gpus = sum(1 for key in rows[0] if key.startswith("util_"))
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    capacity = float(rows[0]["capacity_fps"])

    figure, (left, right) = plt.subplots(1, 2, figsize=(13, 5))
    for policy in policies:
        sweep = sorted((r for r in rows if r["policy"] == policy and r["main"] == "0"),
                       key=lambda r: float(r["offered_load"]))
        x = [float(r["throughput_fps"]) for r in sweep]
        y = [float(r["p95_ms"]) / 1000 for r in sweep]
        left.plot(x, y, "o-", color=COLOURS.get(policy), label=policy)
        main = [r for r in rows if r["policy"] == policy and r["main"] == "1"]
        for r in main:
            left.plot(float(r["throughput_fps"]), float(r["p95_ms"]) / 1000, "*", markersize=14,
                      color=COLOURS.get(policy))
    left.axvline(capacity, color="grey", linestyle=":", label=f"capacity {capacity:.2f}/s")
    left.set_yscale("log")
    left.set_xlabel("throughput (frames/s)")
    left.set_ylabel("p95 latency, queue + render (s, log scale)")
    left.set_title("p95 latency against throughput (offered load swept; * main point)")
    left.grid(True, which="both", alpha=0.3)
    left.legend(loc="upper right")

    width = 0.8 / max(1, len(policies))
    main_load = next((r["offered_load"] for r in rows if r["main"] == "1"), None)
    for i, policy in enumerate(policies):
        main = next((r for r in rows if r["policy"] == policy and r["main"] == "1"), None)
        if main is None:
            continue
        utilisation = [float(main[f"util_{g}"]) for g in range(gpus)]
        right.bar([g + (i - (len(policies) - 1) / 2) * width for g in range(gpus)], utilisation,
                  width, color=COLOURS.get(policy), label=policy)
    right.set_xticks(range(gpus))
    if f"speed_{gpus - 1}" in rows[0]:
        right.set_xticklabels([f"{g}\n{float(rows[0][f'speed_{g}']):g}x"
                               for g in range(gpus)])
    right.set_xlabel("GPU (relative speed)")
    right.set_ylabel("utilisation")
    right.set_ylim(0, 1.2)
    load_text = f"{100 * float(main_load):.0f} %" if main_load else "?"
    right.set_title(f"utilisation per GPU at {load_text} offered load")
    right.grid(True, axis="y", alpha=0.3)
    right.legend(loc="upper center", ncol=3)
    if args.title:
        figure.suptitle(args.title)
    figure.tight_layout()
    figure.savefig(args.out, dpi=110)


if __name__ == "__main__":
    main()
