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
  other fluids beyond 1.3 R, as scripts/laplace.py measures it).
Against sigma (d - 1) / R. The model's constants (band threshold, outer-layer density, C)
are read from `mpsflow check` on the run's case.toml.

Usage: scripts/.venv/bin/python scripts/potential_force.py OUT [t0] [liquid index]
"""
import glob
import os
import re
import subprocess
import sys

import h5py
import numpy as np


def model_constants(out):
    exe = os.path.join(os.path.dirname(__file__), "..", "target", "release", "mpsflow")
    text = subprocess.run([exe, "check", os.path.join(out, "case.toml")], capture_output=True,
                          text=True, check=True).stdout
    m = re.search(r"band below n = ([0-9.eE+-]+) \(outer layer ([0-9.eE+-]+)\).*C = sigma / S = "
                  r"([0-9.eE+-]+) sigma", text)
    if not m:
        sys.exit("potential_force.py: the run's case has no potential model (mpsflow check)")
    return float(m.group(1)), float(m.group(2)), float(m.group(3))


def case_values(out):
    text = open(os.path.join(out, "case.toml")).read()
    dp = float(re.search(r"^spacing = ([0-9.eE+-]+)", text, re.M).group(1))
    support = float(re.search(r"^support = ([0-9.eE+-]+)", text, re.M).group(1))
    sig = [float(x) for x in re.findall(r"^surface_tension = ([0-9.eE+-]+)", text, re.M)]
    return dp, support * dp, sig


def main():
    out = sys.argv[1]
    t0 = float(sys.argv[2]) if len(sys.argv) > 2 else 0.1
    liquid = int(sys.argv[3]) if len(sys.argv) > 3 else 1
    n_b, n_1, k = model_constants(out)
    dp, re_, sig = case_values(out)
    sigma = max(sig)
    rows = []
    for f in sorted(glob.glob(os.path.join(out, "snapshots", "snap_*.h5"))):
        h = h5py.File(f, "r")
        t = float(h.attrs["time"])
        if t < t0:
            continue
        x = h["position"][:]
        kind = h["kind"][:]
        fl = h["fluid"][:]
        p = h["pressure"][:]
        d = x.shape[1]
        liq = np.where((kind == 0) & (fl == liquid))[0]
        # Own-phase neighbours: the liquid, walls and dummies (no wall is near a droplet).
        own = np.where((kind != 0) | (fl == liquid))[0]
        xl = x[liq]
        c = xl.mean(axis=0)
        vol = dp ** d * (np.sqrt(3) / 2 if d == 2 else 1 / np.sqrt(2))
        R = (len(liq) * vol / np.pi) ** 0.5 if d == 2 else (3 * len(liq) * vol / (4 * np.pi)) ** (1 / 3)
        # Band weights.
        dx = xl[:, None, :] - x[own][None, :, :]
        r = np.linalg.norm(dx, axis=2)
        w = np.where((r > 1e-12) & (r < re_), re_ / np.maximum(r, 1e-300) - 1.0, 0.0)
        nd = w.sum(axis=1)
        s = np.clip((n_b - nd) / (n_b - n_1), 0.0, 1.0)
        band = np.where(s > 0)[0]
        xb = xl[band]
        sb = s[band]
        rij = xb[None, :, :] - xb[:, None, :]  # from i to j
        rr = np.linalg.norm(rij, axis=2)
        pair = (rr > 1e-12) & (rr < re_)
        att = np.where(pair, -(rr - dp) * (rr - re_), 0.0)
        cij = k * sigma * sb[:, None] * sb[None, :]
        fmag = cij * att / np.maximum(rr, 1e-300)
        F = (fmag[:, :, None] * rij).sum(axis=1)  # force on i [N per unit depth in 2D, N in 3D]
        er = (xb - c) / np.linalg.norm(xb - c, axis=1)[:, None]
        inward = -(F * er).sum()
        area = 2 * np.pi * R if d == 2 else 4 * np.pi * R ** 2
        dp_force = inward / area
        # Kirkwood-Buff: pair at its midpoint, normal along the radius there.
        mid = 0.5 * (xb[:, None, :] + xb[None, :, :]) - c
        nrm = mid / np.maximum(np.linalg.norm(mid, axis=2), 1e-300)[:, :, None]
        rn = (rij * nrm).sum(axis=2)
        rt2 = rr ** 2 - rn ** 2
        # Each pair once (the double sum counts it twice); in 3D the tangential part is the
        # mean over the two tangential directions.
        tfac = 1.0 if d == 2 else 0.5
        kb = 0.5 * (cij * att * (tfac * rt2 - rn ** 2) / np.maximum(rr, 1e-300))[pair].sum() / area
        # The solver's jump.
        dist = np.linalg.norm(x - c, axis=1)
        inner = (kind == 0) & (fl == liquid) & (dist < 0.5 * R)
        outer = (kind == 0) & (fl != liquid) & (dist > 1.3 * R)
        dp_sim = np.median(p[inner]) - np.median(p[outer])
        rows.append((t, R, len(band), dp_force, kb, dp_sim))
    a = np.array(rows)
    dref = (d - 1) * sigma / a[:, 1].mean()
    print(f"{out}: {len(a)} snapshots from t = {t0} s, R = {a[:, 1].mean() / dp:.2f} d_p, "
          f"band {a[:, 2].mean():.0f} particles, sigma (d-1)/R = {dref:.3f} Pa")
    for name, col in (("dP_force", 3), ("dP_sim", 5)):
        v = a[:, col]
        print(f"  {name:9s} {v.mean():8.3f} Pa (std {v.std():.3f})  {100 * (v.mean() / dref - 1):+.1f}%")
    v = a[:, 4]
    print(f"  T_kb      {v.mean():8.5f} N/m (std {v.std():.5f})  {100 * (v.mean() / sigma - 1):+.1f}% of sigma")


if __name__ == "__main__":
    main()
