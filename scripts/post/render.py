"""Draws a vertical slice of a snapshot as a PNG coloured by fluid, like Figs. 7 and 9 of
Natsui et al. (2014): gas black, the first liquid dark grey, the next liquids lighter,
walls light grey.

usage: python3 scripts/post/render.py RUN_DIR [--times 0.1,0.2] [--png OUT.png] [--axis x|y]
  RUN_DIR   an mpsflow output directory (snapshots/ and case.toml)
  --times   snapshot times to draw side by side (the nearest snapshot each); default: 4 evenly
  --axis    3D: the horizontal axis kept in the picture (the slice is the mid-plane of the
            other); default x
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, plots  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--times", default="")
    ap.add_argument("--png", default="")
    ap.add_argument("--axis", default="x")
    a = ap.parse_args()
    run = Path(a.run)
    case = io.case(run)
    dp = io.spacing(case)
    fluids = case["fluid"]
    times, files = zip(*io.snapshot_times(run))
    if a.times:
        want = [float(t) for t in a.times.split(",")]
    else:
        want = list(np.linspace(times[0], times[-1], 4))
    picks = [min(range(len(times)), key=lambda k: abs(times[k] - t)) for t in want]
    liquid_shades = ["#555555", "#f4f4f4", "#9999cc", "#cc9999"]
    colours, names, li = [], [], 0
    for f in fluids:
        if f.get("gas", False):
            colours.append("#000000")
        else:
            colours.append(liquid_shades[li % len(liquid_shades)])
            li += 1
        names.append(f["name"])
    plt = plots.pyplot()
    fig, axes = plt.subplots(1, len(picks), figsize=(3.2 * len(picks), 4.2), squeeze=False)
    for ax, k in zip(axes[0], picks):
        snap = io.Snapshot(files[k], ("position", "fluid"))
        x, fl = snap.position, snap.fluid
        d = x.shape[1]
        h_axis = 0 if a.axis == "x" else 1
        if d == 3:
            other = 1 - h_axis
            mid = 0.5 * (case["domain"]["lo"][other] + case["domain"]["hi"][other])
            # The lattice layer nearest the mid-plane.
            sel = np.abs(x[:, other] - mid) < 0.5 * dp
            if not sel.any():
                sel = np.abs(x[:, other] - mid) < dp
        else:
            sel = np.ones(len(x), bool)
        xs, zs = x[sel, h_axis], x[sel, d - 1]
        c = np.array(["#bbbbbb"] * sel.sum(), dtype=object)
        fs = fl[sel]
        for i, col in enumerate(colours):
            c[fs == i] = col
        ax.set_facecolor("#ffffff")
        size = 8.0 * (3.0 / max(1.0, (xs.max() - xs.min()) / dp / 20.0))
        ax.scatter(xs, zs, s=size, c=list(c), marker="s", linewidths=0)
        ax.set_aspect("equal")
        ax.set_title(f"t = {times[k]:.3f} s", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    handles = [plt.Line2D([], [], marker="s", ls="", color=col, mec="k", mew=0.3) for col in colours]
    fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=8, frameon=False)
    fig.suptitle(f"{case['name']}: vertical slice, d_p = {dp * 1e3:g} mm", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    plots.save(fig, a.png or str(run / "slices.png"))


if __name__ == "__main__":
    main()
