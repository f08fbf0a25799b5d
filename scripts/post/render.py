"""Draws a vertical slice of a snapshot as a PNG coloured by fluid, like Figs. 7 and 9 of
Natsui et al. (2014): each fluid its own colour (the first gas black, the first liquid dark
grey, the next ones lighter or tinted), walls light grey, void white.

The slice is smooth, not a scatter of particles: on a grid of d_p / 4 in the mid-plane,
each pixel takes the fluid with the largest kernel weight sum_j w(|x - x_j| / (2 d_p)) of
the particles within 2 d_p of it (w = (1 - q)^2), in 3D over the particles of every layer
within that distance of the plane; a pixel with no particle within 2 d_p is void.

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

GAS = ["#000000", "#5b2c83", "#1f5f5f"]
LIQUID = ["#555555", "#e6e6e6", "#8c8cc8", "#c88c8c"]
WALL = "#b0b0b0"
VOID = "#ffffff"


def fluid_colours(fluids):
    """One colour per fluid: gases from GAS, liquids from LIQUID, in case order."""
    out, g, l = [], 0, 0
    for f in fluids:
        if f.get("gas", False) is True:
            out.append(GAS[g % len(GAS)])
            g += 1
        else:
            out.append(LIQUID[l % len(LIQUID)])
            l += 1
    return out


def slice_image(x, label, n_labels, dp, h_axis, other, mid, lo, hi):
    """The label (0..n_labels-1, or -1 for void) of each pixel of the plane other = mid
    over [lo, hi] (horizontal h_axis, vertical the last axis): the label with the largest
    kernel weight sum there."""
    d = x.shape[1]
    h = 2.0 * dp
    px = dp / 4.0
    nx = int(np.ceil((hi[0] - lo[0]) / px))
    nz = int(np.ceil((hi[1] - lo[1]) / px))
    if d == 3:
        near = np.abs(x[:, other] - mid) < h
        x, label = x[near], label[near]
        off = x[:, other] - mid
    else:
        off = np.zeros(len(x))
    u, v = x[:, h_axis], x[:, d - 1]
    acc = np.zeros((n_labels, nz, nx))
    iu = np.floor((u - lo[0]) / px).astype(int)
    iv = np.floor((v - lo[1]) / px).astype(int)
    r = int(np.ceil(h / px))
    for di in range(-r, r + 1):
        for dk in range(-r, r + 1):
            ci, ck = iu + di, iv + dk
            cu = lo[0] + (ci + 0.5) * px
            cv = lo[1] + (ck + 0.5) * px
            q = np.sqrt((cu - u) ** 2 + (cv - v) ** 2 + off ** 2) / h
            ok = (q < 1.0) & (ci >= 0) & (ci < nx) & (ck >= 0) & (ck < nz)
            w = (1.0 - q[ok]) ** 2
            np.add.at(acc, (label[ok], ck[ok], ci[ok]), w)
    best = acc.argmax(axis=0)
    best[acc.sum(axis=0) == 0.0] = -1
    return best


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
    colours = fluid_colours(fluids)
    names = [f["name"] for f in fluids]
    # Labels: the fluids 0..n-1, walls and dummies n.
    palette = colours + [WALL]
    plt = plots.pyplot()
    from matplotlib.colors import ListedColormap
    cmap = ListedColormap([VOID] + palette)
    fig, axes = plt.subplots(1, len(picks), figsize=(3.2 * len(picks), 4.2), squeeze=False)
    dlo, dhi = case["domain"]["lo"], case["domain"]["hi"]
    for ax, k in zip(axes[0], picks):
        snap = io.Snapshot(files[k], ("position", "fluid", "kind"))
        x, fl, kind = snap.position, snap.fluid, snap.kind
        d = x.shape[1]
        h_axis = 0 if a.axis == "x" else 1
        other = 1 - h_axis
        mid = 0.5 * (dlo[other] + dhi[other]) if d == 3 else 0.0
        label = np.where(kind == 0, fl, len(fluids)).astype(int)
        pad = 2.0 * dp
        lo = (dlo[h_axis] - pad, dlo[d - 1] - pad)
        hi = (dhi[h_axis] + pad, dhi[d - 1] + pad)
        img = slice_image(x, label, len(palette), dp, h_axis, other, mid, lo, hi)
        ax.imshow(img + 1, origin="lower", cmap=cmap, vmin=0, vmax=len(palette),
                  extent=(lo[0], hi[0], lo[1], hi[1]), interpolation="nearest")
        ax.set_aspect("equal")
        ax.set_title(f"t = {times[k]:.3f} s", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    handles = [plt.Line2D([], [], marker="s", ls="", color=col, mec="k", mew=0.3)
               for col in colours]
    fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=8, frameon=False)
    fig.suptitle(f"{case['name']}: vertical slice, d_p = {dp * 1e3:g} mm", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    plots.save(fig, a.png or str(run / "slices.png"))


if __name__ == "__main__":
    main()
