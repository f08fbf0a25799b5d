#!/usr/bin/env python3
"""Where across a tank the shallow layers' pressure error lies, and the fluid's number density.

    scripts/.venv/bin/python scripts/validation/hydrostatic_columns.py RUN [--t0 1.0] [--layers 3-7]

Bins the fluid particles of the snapshots with t >= t0 by layer (counted from the top, the
top layer being the 1st, H the centre height of the initial top layer, as in the tests) and
by distance to the nearest walled side face (under 1, 1-2, 2-3 and 3 or more particle
spacings), and prints the relative error of their mean pressure against rho g (H - z) at
the layer's centre, with the number of samples. Then, for the first and last snapshot, the
fluid's number density against n0 (the median over the tank's interior: away from the side
walls, the floor and the surface by 5 d_p) by the same distance bands, over the middle of
the column. docs/validation/hydrostatic.md ("Hydrostatic tank") quotes it.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402

BANDS = [(0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, np.inf)]


def wall_distance(x, case, dp):
    """Distance [d_p] of each point to the nearest walled side face (inf without one)."""
    dim = case["dim"]
    lo, hi = case["domain"]["lo"], case["domain"]["hi"]
    faces = case.get("walls", {}).get("faces", [])
    d = np.full(len(x), np.inf)
    for k, ax in enumerate("xyz"[: dim - 1]):
        if f"-{ax}" in faces:
            d = np.minimum(d, (x[:, k] - lo[k]) / dp)
        if f"+{ax}" in faces:
            d = np.minimum(d, (hi[k] - x[:, k]) / dp)
    return d


def number_density(pos, rows, re):
    n = np.zeros(len(rows))
    for a in range(0, len(rows), 64):
        q = pos[rows[a : a + 64]]
        r = np.linalg.norm(q[:, None, :] - pos[None, :, :], axis=2)
        w = np.where((r < re) & (r > 1e-12), re / np.maximum(r, 1e-300) - 1.0, 0.0)
        n[a : a + 64] = w.sum(axis=1)
    return n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--t0", type=float, default=1.0)
    ap.add_argument("--layers", default="3-7", help="first-last layer, counted from the top")
    a = ap.parse_args()
    first, last = (int(v) for v in a.layers.split("-"))
    case = io.case(a.run)
    dp = io.spacing(case)
    re = io.support_radius(case)
    dim = case["dim"]
    up = dim - 1
    layer = io.layer_height(case)
    rho = case["fluid"][0]["density"]
    g = io.gravity(case)
    files = io.snapshot_paths(a.run)
    f0 = io.Snapshot(files[0], ("position", "kind"))
    x0, k0 = f0.position, f0.kind
    top = x0[k0 == 0, up].max()
    s = np.zeros((last + 1, len(BANDS)))
    c = np.zeros((last + 1, len(BANDS)), int)
    for f in io.snapshots(a.run, ("position", "kind", "pressure"), t0=a.t0):
        x, kind, p = f.position, f.kind, f.pressure
        m = kind == 0
        x, p = x[m], p[m]
        b = np.floor((top - x[:, up]) / layer + 0.5).astype(int)
        dw = wall_distance(x, case, dp)
        for layer_no in range(first, last + 1):
            for j, (lo_, hi_) in enumerate(BANDS):
                sel = (b == layer_no - 1) & (dw >= lo_) & ((dw < hi_) | (hi_ == np.inf))
                s[layer_no, j] += p[sel].sum()
                c[layer_no, j] += sel.sum()
    names = [f"{lo_:g}-{hi_:g} d_p" if np.isfinite(hi_) else f">= {lo_:g} d_p" for lo_, hi_ in BANDS]
    print(f"{a.run}: pressure error by layer and distance to the nearest side wall (t >= {a.t0} s)")
    print("layer  " + "  ".join(f"{n:>18}" for n in names))
    for layer_no in range(first, last + 1):
        exact = rho * g * (layer_no - 1) * layer
        cells = []
        for j in range(len(BANDS)):
            if c[layer_no, j]:
                e = 100.0 * (s[layer_no, j] / c[layer_no, j] - exact) / exact
                cells.append(f"{e:+7.2f}% ({c[layer_no, j]:6d})")
            else:
                cells.append(f"{'-':>18}")
        print(f"{layer_no:5d}  " + "  ".join(cells))
    for fn in (files[0], files[-1]):
        f = io.Snapshot(fn, ("position", "kind"))
        t, pos, kind = f.time, f.position, f.kind
        rows = np.where(kind == 0)[0]
        x = pos[rows]
        n = number_density(pos, rows, re)
        dw = wall_distance(x, case, dp)
        z = x[:, up]
        mid = (z > x0[k0 == 0, up].min() + 5 * dp) & (z < top - 5 * dp)
        inner = mid & (dw >= 5)
        if not inner.any():
            inner = mid
        n0 = np.median(n[inner])
        print(f"t = {t:.3f} s: fluid number density / n0 over the middle of the column (n0 = {n0:.4f}, interior median)")
        for (lo_, hi_), name in zip(BANDS, names):
            sel = mid & (dw >= lo_) & ((dw < hi_) | (hi_ == np.inf))
            if sel.any():
                r = n[sel] / n0
                print(f"  {name:>10}: mean {r.mean():.4f}, min {r.min():.4f}, max {r.max():.4f} ({sel.sum()} particles)")


if __name__ == "__main__":
    main()
