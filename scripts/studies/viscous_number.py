#!/usr/bin/env python3
"""The kinematic viscosity each fluid particle feels, against the viscous time-step limit.

    scripts/.venv/bin/python scripts/studies/viscous_number.py RUN [--every 6]

For every --every'th snapshot of a run, computes per fluid particle i the neighbourhood's
kinematic viscosity nu_eff,i = sum_j (mu_ij / rho_i) w_ij / n0 of the explicit viscous term
(src/viscosity.rs), with mu_ij the pair mean of the run's `physics.viscosity_mean` between
fluid particles and mu_i against walls; in a fluid's bulk it is that fluid's nu. Prints its
largest value and 99.9th percentile, and the largest viscous number nu_eff dt / d_p^2 at the
run's step (the explicit term is stable for certain while (2d / lambda) nu_eff dt <= 1, i.e.
nu_eff dt / d_p^2 <= lambda / (2d d_p^2), 0.355 on the 2D hex lattice). n0 is the largest
number density at the first snapshot (the lattice's interior value). docs/method.md
("Time-step limits") quotes it.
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
    ap.add_argument("--every", type=int, default=6)
    a = ap.parse_args()
    case = io.case(a.run)
    dp = io.spacing(case)
    re = io.support_radius(case)
    fluids = case["fluid"]
    rho = np.array([f["density"] for f in fluids])
    mu = rho * np.array([f["viscosity"] for f in fluids])
    mean = case.get("physics", {}).get("viscosity_mean", "harmonic")
    s = io.stats_array(a.run)
    st, sdt = s["time"], s["dt"]
    files = io.snapshot_paths(a.run)
    n0 = None
    print(f"{a.run}: viscosity mean {mean}, d_p = {dp:g} m")
    for k, fn in enumerate(files):
        if k % a.every and k != len(files) - 1 and n0 is not None:
            continue
        f = io.Snapshot(fn, ("position", "fluid"))
        x, fl, t = f.position, f.fluid, f.time
        dim = x.shape[1]
        cell = np.floor(x / re).astype(np.int64)
        key = np.zeros(len(x), dtype=np.int64)
        for d in range(dim):
            key = key * 1_000_003 + cell[:, d]
        order = np.argsort(key)
        ks = key[order]
        fluid = np.where(fl >= 0)[0]
        nsum = np.zeros(len(x))
        wsum = np.zeros(len(x))
        offsets = np.array(np.meshgrid(*[[-1, 0, 1]] * dim)).reshape(dim, -1).T
        for off in offsets:
            k2 = np.zeros(len(fluid), dtype=np.int64)
            for d in range(dim):
                k2 = k2 * 1_000_003 + cell[fluid, d] + off[d]
            lo = np.searchsorted(ks, k2, "left")
            hi = np.searchsorted(ks, k2, "right")
            for ii, i in enumerate(fluid):
                js = order[lo[ii]:hi[ii]]
                js = js[js != i]
                r = np.linalg.norm(x[js] - x[i], axis=1)
                m = r < re
                js, r = js[m], r[m]
                w = re / r - 1.0
                mi = mu[fl[i]]
                mj = np.where(fl[js] >= 0, mu[np.maximum(fl[js], 0)], mi)
                if mean == "arithmetic":
                    mij = 0.5 * (mi + mj)
                else:
                    s = mi + mj
                    mij = np.where(s > 0, 2.0 * mi * mj / np.where(s > 0, s, 1.0), 0.0)
                # Walls keep mu_i whichever the mean.
                mij = np.where(fl[js] >= 0, mij, mi)
                nsum[i] += np.sum(mij * w) / rho[fl[i]]
                wsum[i] += np.sum(w)
        if n0 is None:
            n0 = wsum[fluid].max()
        nu = nsum[fluid] / n0
        # The step that follows the snapshot.
        dt = sdt[min(np.searchsorted(st, t + 1e-12), len(sdt) - 1)]
        print(
            f"t = {t:.3f} s: nu_eff max {nu.max():.4g} m^2/s, 99.9th percentile "
            f"{np.percentile(nu, 99.9):.4g}; at dt = {dt:.4g} s the largest viscous number "
            f"nu_eff dt / d_p^2 = {nu.max() * dt / dp**2:.3f}"
        )


if __name__ == "__main__":
    main()
