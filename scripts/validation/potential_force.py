#!/usr/bin/env python3
"""What the potential surface-tension model (seed eq. 12) asks of the pressure of a droplet.

For a static droplet run with `surface_tension.model = "potential"` (cases/laplace_2d.toml,
cases/laplace_3d.toml), per snapshot from t0 on, recomputes from the particles the model's
band weights and pair forces (src/surface_tension.rs) and prints:
- dP_force: the pressure jump the force needs to be balanced, the inward radial force of the
  band summed over the droplet's particles per unit area of its interface
  (sum_i F_i . (-e_r) / (2 pi R) in 2D, / (4 pi R^2) in 3D);
- T_kb: the tension of the band by the Kirkwood-Buff sum over its pairs, tangential minus
  normal components, per unit length (2D) or area (3D) of the interface;
- dP_sim: the jump the solver gave (median pressure within R/2 of the centre minus that of the
  other fluids beyond 1.3 R, as scripts/validation/laplace.py measures it).
Against sigma (d - 1) / R. The model's constants (band threshold, outer-layer density, C)
are read from `mpsflow check` on the run's case.toml.

With --flat the run is a flat liquid layer across a laterally periodic box
(cases/flat_interface_2d.toml): T_kb is then per unit length of each of its two interfaces,
the normal is the vertical axis, and dP_sim is the liquid's median pressure within a quarter
of its thickness of its mid-plane minus that of the other fluids more than 3 d_p beyond it.

Usage: scripts/.venv/bin/python scripts/validation/potential_force.py OUT [--t0 T] [--t1 T]
       [--liquid INDEX] [--flat] [--profile]
"""
import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics  # noqa: E402


def model_constants(out):
    text = subprocess.run([io.binary(), "check", os.path.join(out, "case.toml")], capture_output=True,
                          text=True, check=True).stdout
    m = re.search(r"band below n = ([0-9.eE+-]+) \(outer layer ([0-9.eE+-]+)\).*C = sigma / S = "
                  r"([0-9.eE+-]+) sigma", text)
    if not m:
        sys.exit("potential_force.py: the run's case has no potential model (mpsflow check)")
    return float(m.group(1)), float(m.group(2)), float(m.group(3))


def case_values(out):
    case = io.case(out)
    dom = case["domain"]
    size = np.array(dom["hi"]) - np.array(dom["lo"])
    periodic = np.array(dom.get("periodic") or [False] * len(size), dtype=bool)
    sig = [f.get("surface_tension", 0.0) for f in case["fluid"]]
    fill = io.LATTICE_FILL[io.lattice(case)]
    return io.spacing(case), io.support_radius(case), sig, size, periodic, fill


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("--t0", type=float, default=0.1, help="first snapshot time [s]")
    ap.add_argument("--t1", type=float, default=float("inf"), help="last snapshot time [s]")
    ap.add_argument("--liquid", type=int, default=1, help="index of the liquid in the case")
    ap.add_argument("--flat", action="store_true", help="a flat layer, not a droplet")
    ap.add_argument("--profile", action="store_true",
                    help="also print the droplet's mean pressure by distance from its centre "
                         "(bins of d_p / 2), relative to the other fluids beyond 1.3 R")
    args = ap.parse_args()
    out, t0, liquid = args.out, args.t0, args.liquid
    n_b, n_1, k = model_constants(out)
    dp, re_, sig, size, periodic, fill = case_values(out)
    box = np.where(periodic, size, 1.0)

    def image(v):
        """Minimum image of difference vectors along the periodic axes."""
        return v - periodic * box * np.round(v / box)

    # The droplet's tension against the other fluid (the cases give it to the liquid only).
    sigma = max(sig)
    rows = []
    nbin = 40
    psum, pcnt = np.zeros(nbin), np.zeros(nbin)
    for h in io.snapshots(out, ("position", "kind", "fluid", "pressure"), t0, args.t1, eps=1e-9):
        t, x, kind, fl, p = h.time, h.position, h.kind, h.fluid, h.pressure
        d = x.shape[1]
        liq = np.where((kind == 0) & (fl == liquid))[0]
        xl = x[liq]
        vol = fill * dp ** d
        if args.flat:
            c = xl.mean(axis=0)
            thick = len(liq) * vol / np.prod(size[:-1])
            near = np.abs(x[:, -1] - c[-1]) < 0.5 * thick + 3 * re_
            R = thick
        else:
            c = xl.mean(axis=0)
            near = np.linalg.norm(x - c, axis=1) < np.linalg.norm(xl - c, axis=1).max() + 2 * re_
            R = metrics.equivalent_radius(len(liq), vol, d)
        # Own-phase neighbours: the liquid, walls and dummies (no wall is near the interface).
        own = np.where(((kind != 0) | (fl == liquid)) & near)[0]
        # Band weights.
        r = np.linalg.norm(image(xl[:, None, :] - x[own][None, :, :]), axis=2)
        w = np.where((r > 1e-12) & (r < re_), re_ / np.maximum(r, 1e-300) - 1.0, 0.0)
        s = np.clip((n_b - w.sum(axis=1)) / (n_b - n_1), 0.0, 1.0)
        band = np.where(s > 0)[0]
        xb = xl[band]
        sb = s[band]
        rij = image(xb[None, :, :] - xb[:, None, :])  # from i to j
        rr = np.linalg.norm(rij, axis=2)
        pair = (rr > 1e-12) & (rr < re_)
        att = np.where(pair, -(rr - dp) * (rr - re_), 0.0)
        cij = k * sigma * sb[:, None] * sb[None, :]
        fmag = cij * att / np.maximum(rr, 1e-300)
        F = (fmag[:, :, None] * rij).sum(axis=1)  # force on i [N per unit depth in 2D, N in 3D]
        if args.flat:
            # Normal: the vertical axis; two interfaces of the box's lateral size each.
            area = 2 * np.prod(size[:-1])
            dp_force = 0.0
            rn = rij[:, :, -1]
        else:
            er = (xb - c) / np.linalg.norm(xb - c, axis=1)[:, None]
            area = 2 * np.pi * R if d == 2 else 4 * np.pi * R ** 2
            dp_force = -(F * er).sum() / area
            # Kirkwood-Buff: pair at its midpoint, normal along the radius there.
            mid = xb[:, None, :] + 0.5 * rij - c
            nrm = mid / np.maximum(np.linalg.norm(mid, axis=2), 1e-300)[:, :, None]
            rn = (rij * nrm).sum(axis=2)
        rt2 = rr ** 2 - rn ** 2
        # Each pair once (the double sum counts it twice); in 3D the tangential part is the
        # mean over the two tangential directions.
        tfac = 1.0 if d == 2 else 0.5
        kb = 0.5 * (cij * att * (tfac * rt2 - rn ** 2) / np.maximum(rr, 1e-300))[pair].sum() / area
        # The solver's jump.
        if args.flat:
            dz = np.abs(x[:, -1] - c[-1])
            inner = (kind == 0) & (fl == liquid) & (dz < 0.25 * thick)
            outer = (kind == 0) & (fl != liquid) & (dz > 0.5 * thick + 3 * dp)
        else:
            dist = np.linalg.norm(x - c, axis=1)
            inner = (kind == 0) & (fl == liquid) & (dist < 0.5 * R)
            outer = (kind == 0) & (fl != liquid) & (dist > 1.3 * R)
        dp_sim = np.median(p[inner]) - np.median(p[outer])
        if args.profile and not args.flat:
            lb = np.minimum((dist[liq] / (0.5 * dp)).astype(int), nbin - 1)
            np.add.at(psum, lb, p[liq] - np.median(p[outer]))
            np.add.at(pcnt, lb, 1)
        rows.append((t, R, len(band), dp_force, kb, dp_sim))
    if not rows:
        sys.exit(f"potential_force.py: no snapshot of {out} in [{t0}, {args.t1}] s")
    a = np.array(rows)
    if args.flat:
        print(f"{out}: {len(a)} snapshots in [{t0}, {args.t1}] s, flat layer "
              f"{a[:, 1].mean() / dp:.2f} d_p thick, band {a[:, 2].mean():.0f} particles")
        v = a[:, 5]
        print(f"  dP_sim    {v.mean():8.3f} Pa (std {v.std():.3f})  (no jump at a flat interface)")
    else:
        dref = (d - 1) * sigma / a[:, 1].mean()
        print(f"{out}: {len(a)} snapshots in [{t0}, {args.t1}] s, R = {a[:, 1].mean() / dp:.2f} d_p, "
              f"band {a[:, 2].mean():.0f} particles, sigma (d-1)/R = {dref:.3f} Pa")
        for name, col in (("dP_force", 3), ("dP_sim", 5)):
            v = a[:, col]
            print(f"  {name:9s} {v.mean():8.3f} Pa (std {v.std():.3f})  "
                  f"{100 * (v.mean() / dref - 1):+.1f}%")
    if args.profile and not args.flat:
        print("  liquid pressure by distance from the centre [d_p]: mean p - p_outside [Pa]")
        print("   " + " ".join(f"{0.5 * b:.1f}-{0.5 * (b + 1):.1f}:{psum[b] / pcnt[b]:.2f}"
                               for b in range(nbin) if pcnt[b] > 0))
    v = a[:, 4]
    print(f"  T_kb      {v.mean():8.5f} N/m (std {v.std():.5f})  {100 * (v.mean() / sigma - 1):+.1f}% of sigma")


if __name__ == "__main__":
    main()
