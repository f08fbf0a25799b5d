"""Time series of a bubble case from stats.csv: the bubble's top and centroid height, its
width D_x and height D_z and their ratio, the liquids' maximum heights and the interface
area ratios A/A0 (seed Figs. 6, 8, 10, 12).

usage: python3 scripts/post/plot_bubble.py RUN_DIR [RUN_DIR ...] [--gas bubble] [--png OUT.png]
                                          [--areas water_oil,oil_air]
  --areas   the fluid pairs whose A/A0 is drawn (default: every pair but the gas's own)
"""
import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, plots  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--gas", default="bubble")
    ap.add_argument("--png", default="")
    ap.add_argument("--areas", default="")
    a = ap.parse_args()
    only = [p for p in a.areas.split(",") if p]
    plt = plots.pyplot()
    fig, ax = plt.subplots(1, 4, figsize=(15, 3.6))
    for run in a.runs:
        s = io.stats(run)
        t = s["time"]
        g = a.gas
        lab = Path(run).name
        zc = io.centroid_key(s, g)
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
                if only and k[11:] not in only:
                    continue
                if not only and g in k and k.endswith(("_air", f"_{g}")) and "water_oil" not in k:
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
    plots.save(fig, a.png or str(Path(a.runs[0]) / "bubble.png"))


if __name__ == "__main__":
    main()
