"""Hysing et al. (2009) test case 1 metrics of hysing_2d runs, against the reference of
../shared/reference/validation.md (TP2D):

- V_max: the maximum of the rise velocity V_c (mean vertical velocity of the bubble's
  particles, stats.csv) and its time; also the maximum of the centroid velocity
  dy_c/dt over windows of 0.1 s (the same quantity with the particle jitter filtered out:
  for a fixed set of particles the mean velocity is the centroid's velocity);
- y_c(3): the centroid height at t = 3;
- c_min: the minimum circularity c = pi d_a / P_b over the snapshots, where the bubble's
  outline is the 0.5 contour of its Shepard-smoothed colour function (Wendland-like kernel of
  radius 2 d_p sampled on a grid of d_p / 4), P_b that contour's length and d_a the diameter
  of the circle with the contour's area; also divided by the same measure of the initial
  circle, c(0), whose outline of lattice particles is not smooth.

usage: python3 scripts/hysing.py RUN_DIR [RUN_DIR ...]
"""
import bisect
import csv
import glob
import math
import sys
import tomllib
from pathlib import Path

V_MAX, T_VMAX, YC3, C_MIN, T_CMIN = 0.2417, 0.921, 1.0813, 0.9013, 1.900
WINDOW = 0.1


def circularity(path, bubble, dp):
    """Circularity of the bubble in one snapshot (None without h5py)."""
    try:
        import contourpy
        import h5py
        import numpy as np
    except ImportError:
        return None, None
    with h5py.File(path) as h:
        t = float(h.attrs["time"])
        x = h["position"][:]
        fl = h["fluid"][:]
    fluid = fl >= 0
    x, inb = x[fluid], fl[fluid] == bubble
    b = x[inb]
    pad = 3 * dp
    lo = b.min(axis=0) - pad
    hi = b.max(axis=0) + pad
    near = np.all((x > lo - 2 * dp) & (x < hi + 2 * dp), axis=1)
    x, inb = x[near], inb[near]
    h_ = dp / 4
    nx = int(math.ceil((hi[0] - lo[0]) / h_)) + 1
    ny = int(math.ceil((hi[1] - lo[1]) / h_)) + 1
    num = np.zeros((ny, nx))
    den = np.zeros((ny, nx))
    radius = 2 * dp
    ix0 = np.rint((x[:, 0] - lo[0]) / h_).astype(int)
    iy0 = np.rint((x[:, 1] - lo[1]) / h_).astype(int)
    reach = int(math.ceil(radius / h_))
    for oy in range(-reach, reach + 1):
        for ox in range(-reach, reach + 1):
            ix, iy = ix0 + ox, iy0 + oy
            ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
            gx = lo[0] + ix[ok] * h_
            gy = lo[1] + iy[ok] * h_
            r = np.hypot(gx - x[ok, 0], gy - x[ok, 1]) / radius
            w = np.where(r < 1, (1 - r) ** 4 * (1 + 4 * r), 0.0)
            np.add.at(den, (iy[ok], ix[ok]), w)
            np.add.at(num, (iy[ok], ix[ok]), w * inb[ok])
    colour = np.where(den > 0, num / np.maximum(den, 1e-300), 0.0)
    gx = lo[0] + np.arange(nx) * h_
    gy = lo[1] + np.arange(ny) * h_
    lines = contourpy.contour_generator(gx, gy, colour).lines(0.5)
    if not lines:
        return t, None
    line = max(lines, key=len)
    seg = np.diff(line, axis=0)
    perimeter = np.hypot(seg[:, 0], seg[:, 1]).sum()
    xs, ys = line[:, 0], line[:, 1]
    area = 0.5 * abs(np.dot(xs[:-1], ys[1:]) - np.dot(xs[1:], ys[:-1]))
    return t, math.pi * 2 * math.sqrt(area / math.pi) / perimeter


def main():
    for run in sys.argv[1:]:
        run = Path(run)
        case = tomllib.loads((run / "case.toml").read_text())
        dp = case["particles"]["spacing"]
        bubble = [f["name"] for f in case["fluid"]].index("bubble")
        with open(run / "stats.csv") as f:
            rows = list(csv.DictReader(f))
        t = [float(r["time"]) for r in rows]
        v = [float(r["bubble_rise_velocity"]) for r in rows]
        y = [float(r["bubble_centroid_y"]) for r in rows]
        k = max(range(len(v)), key=lambda i: v[i])
        k3 = min(range(len(t)), key=lambda i: abs(t[i] - 3.0))

        def yc(tt):
            return y[min(bisect.bisect_left(t, tt), len(t) - 1)]

        vs, ts = 0.0, 0.0
        tt = WINDOW / 2
        while tt + WINDOW / 2 <= t[-1]:
            vv = (yc(tt + WINDOW / 2) - yc(tt - WINDOW / 2)) / WINDOW
            if vv > vs:
                vs, ts = vv, tt
            tt += 0.01
        circ = [circularity(s, bubble, dp) for s in sorted(glob.glob(str(run / "snapshots" / "snap_*.h5")))]
        circ = [(c, tc) for tc, c in circ if c is not None]
        cmin = ""
        if circ:
            c, tc = min(circ)
            c0 = min(circ, key=lambda x: x[1])[0]
            cmin = (f", c_min {c:.4f} at t = {tc:.2f} ({100 * (c / C_MIN - 1):+.1f}%); measured "
                    f"on the initial circle c(0) = {c0:.4f}, c_min / c(0) = {c / c0:.4f} "
                    f"({100 * (c / c0 / C_MIN - 1):+.1f}%)")
        print(f"h = 1/{1 / dp:.0f}: V_max {v[k]:.4f} at t = {t[k]:.3f} ({100 * (v[k] / V_MAX - 1):+.1f}%), "
              f"{WINDOW} s window {vs:.4f} at t = {ts:.2f} ({100 * (vs / V_MAX - 1):+.1f}%), "
              f"y_c({t[k3]:.2f}) = {y[k3]:.4f} ({100 * (y[k3] / YC3 - 1):+.1f}%){cmin}")


if __name__ == "__main__":
    main()
