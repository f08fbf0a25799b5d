"""Laplace pressure of the static droplet runs (cases/laplace_2d.toml, laplace_3d.toml):
time-averaged jump between the water within R/2 of its centre and the air beyond 1.3 R
(medians per snapshot, mean over the snapshots with t >= T0), against sigma / R (2D) or
2 sigma / R (3D), with R from the water's volume; and the parasitic speed (rms over the water).

usage: python3 scripts/validation/laplace.py RUN_DIR [T0]
"""
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics  # noqa: E402


def main():
    run = Path(sys.argv[1])
    t0 = float(sys.argv[2]) if len(sys.argv) > 2 else 0.1
    case = io.case(run)
    dim = case["dim"]
    dp = io.spacing(case)
    liq = io.fluid_index(case, "water")
    sigma = case["fluid"][liq]["surface_tension"]
    vp = io.particle_volume(case)
    jumps, speeds, radius = [], [], 0.0
    for h in io.snapshots(run, ("position", "velocity", "pressure", "fluid"), t0=t0):
        x, p, fl = h.position, h.pressure, h.fluid
        v = np.linalg.norm(h.velocity, axis=1)
        w = fl == liq
        c = x[w].mean(axis=0)
        r = np.linalg.norm(x - c, axis=1)
        radius = metrics.equivalent_radius(w.sum(), vp, dim)
        gas = (fl >= 0) & ~w
        jumps.append(metrics.droplet_jump(r, p, w, gas, radius))
        speeds.append(math.sqrt((v[w] ** 2).mean()))
    ref = sigma / radius if dim == 2 else 2 * sigma / radius
    j = np.array(jumps)
    model = case.get("surface_tension", {}).get("model", "csf")
    print(f"{case['name']} ({model}): R = {radius * 1e3:.2f} mm = {radius / dp:.1f} d_p, "
          f"jump {j.mean():.3f} Pa (std {j.std():.3f}, {len(j)} snapshots), reference {ref:.3f} Pa, "
          f"error {metrics.pct(j.mean(), ref):+.1f}%, parasitic rms speed {np.mean(speeds):.4f} m/s")


if __name__ == "__main__":
    main()
