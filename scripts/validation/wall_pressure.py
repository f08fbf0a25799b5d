#!/usr/bin/env python3
"""Time-averaged pressure of the wall particles near and above the water line of a tank run.

    scripts/.venv/bin/python scripts/validation/wall_pressure.py RUN [--t0 1.0] [--layers 2]

For each height level of the wall particles (in layers of the lattice relative to H, the
centre height of the initial top fluid layer) from `--layers` below H to the top of the
domain, and for each kind of place (a side face, or an edge where two side faces meet),
prints the mean of the wall particles' time-averaged pressure over the snapshots with
t >= t0, their range, and the fraction of them at p = 0 (Dirichlet) on average; and, from the
first snapshot, their neighbour count against N0 (the count of an interior particle).
docs/validation/hydrostatic.md ("The number-density term and the time step", "Hydrostatic tank") quotes it.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--t0", type=float, default=1.0)
    ap.add_argument("--layers", type=int, default=2)
    a = ap.parse_args()
    case = io.case(a.run)
    dp = io.spacing(case)
    re = io.support_radius(case)
    dim = case["dim"]
    lo = np.array(case["domain"]["lo"], float)
    hi = np.array(case["domain"]["hi"], float)
    layer = io.layer_height(case)
    f0 = io.first_snapshot(a.run, ("position", "kind", "id"))
    x0, k0, id0 = f0.position, f0.kind, f0.id
    up = dim - 1
    top = x0[k0 == 0, up].max()
    walls = np.where((k0 == 1) & (x0[:, up] > top - (a.layers + 0.5) * layer))[0]
    # Place: near how many side faces (within one spacing of the domain's side faces).
    sides = np.zeros(len(walls), int)
    for ax in range(up):
        near_lo = np.abs(x0[walls, ax] - lo[ax]) < dp
        near_hi = np.abs(x0[walls, ax] - hi[ax]) < dp
        sides += (near_lo | near_hi).astype(int)
    place = np.where(sides >= 2, "edge", "face")
    level = np.round((x0[walls, up] - top) / layer).astype(int)
    # Neighbour counts in the first snapshot, and N0: the count of the fluid particle
    # nearest the middle of the fluid.
    def count(i):
        d = np.linalg.norm(x0 - x0[i], axis=1)
        return np.count_nonzero((d > 0) & (d < re))

    counts = np.array([count(i) for i in walls])
    fluid = np.where(k0 == 0)[0]
    mid = 0.5 * (x0[fluid].min(axis=0) + x0[fluid].max(axis=0))
    n0_count = count(fluid[np.argmin(np.linalg.norm(x0[fluid] - mid, axis=1))])
    # Time-averaged pressures by id.
    want = {int(v): c for c, v in enumerate(id0[walls])}
    psum = np.zeros(len(walls))
    pzero = np.zeros(len(walls))
    nsnap = 0
    for f in io.snapshots(a.run, ("id", "pressure"), t0=a.t0):
        ids, p = f.id, f.pressure
        for j, v in enumerate(ids):
            c = want.get(int(v))
            if c is not None:
                psum[c] += p[j]
                pzero[c] += p[j] == 0.0
        nsnap += 1
    if nsnap == 0:
        raise SystemExit(f"no snapshot with t >= {a.t0}")
    pm, pz = psum / nsnap, pzero / nsnap
    print(f"{a.run}: wall particles from {a.layers} layers below H = {top:.4f} m up, "
          f"{nsnap} snapshots from t = {a.t0} s; N0 (interior count) = {n0_count}")
    print("  level[layers]  place  count   mean p [Pa]   range [Pa]          p = 0   N/N0")
    for lv in sorted(set(level)):
        for pl in ("face", "edge"):
            m = (level == lv) & (place == pl)
            if not m.any():
                continue
            nn = counts[m] / n0_count
            print(f"  {lv:+13d}  {pl:5s}  {m.sum():5d}  {pm[m].mean():11.1f}   "
                  f"{pm[m].min():8.1f} .. {pm[m].max():7.1f}  {100 * pz[m].mean():5.0f}%  "
                  f"{nn.min():.2f}-{nn.max():.2f}")


if __name__ == "__main__":
    main()
