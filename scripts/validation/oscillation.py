"""Period of the mode-2 oscillation of droplet runs (cases/oscillating_2d.toml): the
difference of the water's extents along x and along the vertical over the snapshots, its
period from a damped-cosine least-squares fit, against Rayleigh/Lamb's
omega^2 = 6 sigma / (R^3 (rho_in + rho_out)) (2D). With several runs (an ensemble that
differs only in the CG tolerance, `scripts/validation/oscillation`) it also prints the median period:
one run's period is chaotic (docs/validation/oscillating-droplet.md).

With --drift, also the water's mean velocity and its angular velocity about its centroid
(L / I) every 0.05 s: a droplet released symmetric in zero gravity should neither drift nor
spin.

usage: python3 scripts/validation/oscillation.py [--drift] RUN_DIR [RUN_DIR ...]
"""
import math
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics  # noqa: E402


def period_of(run):
    case = io.case(run)
    water = io.fluid_index(case, "water")
    w, air = case["fluid"][water], case["fluid"][io.fluid_index(case, "air")]
    t, a = [], []
    for h in io.snapshots(run, ("position", "fluid")):
        x = h.position
        m = h.fluid == water
        t.append(h.time)
        a.append((x[m, 0].max() - x[m, 0].min()) - (x[m, -1].max() - x[m, -1].min()))
        n = m.sum()
    R = metrics.equivalent_radius(n, io.particle_volume(case), 2)
    omega = math.sqrt(6 * w["surface_tension"] / (R ** 3 * (w["density"] + air["density"])))
    ref = 2 * math.pi / omega
    a = np.array(a)
    t = np.array(t)
    # Least-squares fit of c + e^(-d t) (p cos(w t) + q sin(w t)) over a grid of w and d:
    # the period is 2 pi / w of the best fit (robust to the particle noise of the extents).
    best = None
    for w_ in np.linspace(0.3 * omega, 3.0 * omega, 1000):
        for d_ in np.linspace(0.0, 5.0, 26):
            e = np.exp(-d_ * t)
            m = np.stack([np.ones_like(t), e * np.cos(w_ * t), e * np.sin(w_ * t)], axis=1)
            coef, res, *_ = np.linalg.lstsq(m, a, rcond=None)
            r = float(np.sum((m @ coef - a) ** 2))
            if best is None or r < best[0]:
                best = (r, w_, d_, coef)
    _, w_fit, d_fit, coef = best
    period = 2 * math.pi / w_fit
    rms = math.sqrt(best[0] / len(t))
    tol = case.get("pressure", {}).get("tolerance")
    print(f"{run}: CG tolerance {tol}, R = {R * 1e3:.2f} mm, amplitude {a[0] * 1e3:.2f} mm "
          f"at t = 0, fit over {t[-1]:.2f} s: period {period:.4f} s, Rayleigh {ref:.4f} s, "
          f"error {100 * (period / ref - 1):+.1f}%, decay rate {d_fit:.2f} 1/s, "
          f"fit residual {rms * 1e3:.2f} mm")
    return period, ref


def drift(run):
    water = io.fluid_index(io.case(run), "water")
    rows, last = [], -1.0
    for t, f in io.snapshot_times(run):
        if t < last + 0.05 - 1e-9:
            continue
        last = t
        h = io.Snapshot(f, ("position", "velocity", "fluid"))
        m = h.fluid == water
        d = h.position[m]
        d = d - d.mean(axis=0)
        v = h.velocity[m]
        u = v.mean(axis=0)
        spin = np.mean(d[:, 0] * v[:, -1] - d[:, -1] * v[:, 0]) / np.mean((d ** 2).sum(axis=1))
        rows.append(f"t {t:.2f}: mean velocity ({u[0] * 1e3:+.2f}, {u[-1] * 1e3:+.2f}) mm/s, "
                    f"angular velocity {spin:+.3f} rad/s")
    print(f"{run}: drift of the water\n  " + "\n  ".join(rows))


args = sys.argv[1:]
show_drift = "--drift" in args
args = [a for a in args if a != "--drift"]
results = [period_of(Path(r)) for r in args]
if show_drift:
    for r in args:
        drift(Path(r))
if len(results) > 1:
    periods = [p for p, _ in results]
    ref = results[0][1]
    med = statistics.median(periods)
    print(f"{len(periods)} runs: median period {med:.4f} s, error {100 * (med / ref - 1):+.1f}%; "
          f"single runs {100 * (min(periods) / ref - 1):+.1f}% to "
          f"{100 * (max(periods) / ref - 1):+.1f}%")
