"""Time series of a bubble case from stats.csv: the bubble's top and centroid height, its
width D_x and height D_z and their ratio, the liquids' maximum heights and the interface
area ratios A/A0 (seed Figs. 6, 8, 10, 12).

usage: python3 scripts/post/plot_bubble.py RUN_DIR [RUN_DIR ...] [--gas bubble] [--png OUT.png]
"""
import argparse
import csv
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def load(run):
    with open(Path(run) / "stats.csv") as f:
        rows = list(csv.DictReader(f))
    cols = {k: [float(r[k]) for r in rows] for k in rows[0]}
    return cols


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--gas", default="bubble")
    ap.add_argument("--png", default="")
    a = ap.parse_args()
    fig, ax = plt.subplots(1, 4, figsize=(15, 3.6))
    for run in a.runs:
        s = load(run)
        t = s["time"]
        g = a.gas
        lab = Path(run).name
        zc = [k for k in s if k.startswith(f"{g}_centroid_")][-1]
        ax[0].plot(t, s[f"{g}_top"], label=f"{lab}: top")
        ax[0].plot(t, s[zc], "--", label=f"{lab}: centroid")
        for k in s:
            if k.startswith("max_height_"):
                ax[0].plot(t, s[k], ":", label=f"{lab}: {k}")
        ax[1].plot(t, s[f"{g}_width"], label=f"{lab}: D_x")
        ax[1].plot(t, s[f"{g}_height"], "--", label=f"{lab}: D_z")
        ax[2].plot(t, [w / h if h > 0 else math.nan for w, h in zip(s[f"{g}_width"], s[f"{g}_height"])], label=lab)
        for k in s:
            if k.startswith("area_ratio_") and not all(math.isnan(v) for v in s[k]):
                if g in k and k.endswith(("_air", f"_{g}")) and "water_oil" not in k:
                    continue
                ax[3].plot(t, s[k], label=f"{lab}: {k[11:]}")
    ax[0].set_ylabel("height [m]")
    ax[1].set_ylabel("bubble size [m]")
    ax[2].set_ylabel("D_x / D_z")
    ax[3].set_ylabel("A / A0")
    for x in ax:
        x.set_xlabel("t [s]")
        x.grid(alpha=0.3)
        x.legend(fontsize=6)
    fig.tight_layout()
    out = a.png or str(Path(a.runs[0]) / "bubble.png")
    fig.savefig(out, dpi=110)
    print("wrote", out)


if __name__ == "__main__":
    main()
