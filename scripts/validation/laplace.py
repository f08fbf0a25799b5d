"""Laplace pressure of the static droplet runs (cases/laplace_2d.toml, laplace_3d.toml):
time-averaged jump between the water within R/2 of its centre and the air beyond 1.3 R
(medians per snapshot, mean over the snapshots with t >= T0), against sigma / R (2D) or
2 sigma / R (3D), with R from the water's volume; and the parasitic speed (rms over the water).

usage: python3 scripts/validation/laplace.py RUN_DIR [T0]
"""
import glob
import math
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np


def main():
    run = Path(sys.argv[1])
    t0 = float(sys.argv[2]) if len(sys.argv) > 2 else 0.1
    case = tomllib.loads((run / "case.toml").read_text())
    dim = case["dim"]
    dp = case["particles"]["spacing"]
    names = [f["name"] for f in case["fluid"]]
    liq = names.index("water")
    sigma = case["fluid"][liq]["surface_tension"]
    vp = dp * dp * math.sqrt(3) / 2 if dim == 2 else dp ** 3 / math.sqrt(2)
    jumps, speeds, radius = [], [], 0.0
    for f in sorted(glob.glob(str(run / "snapshots" / "snap_*.h5"))):
        with h5py.File(f) as h:
            if h.attrs["time"] < t0:
                continue
            x = h["position"][:]
            v = np.linalg.norm(h["velocity"][:], axis=1)
            p = h["pressure"][:]
            fl = h["fluid"][:]
        w = fl == liq
        c = x[w].mean(axis=0)
        r = np.linalg.norm(x - c, axis=1)
        vol = w.sum() * vp
        radius = math.sqrt(vol / math.pi) if dim == 2 else (3 * vol / (4 * math.pi)) ** (1 / 3)
        gas = (fl >= 0) & ~w
        jumps.append(np.median(p[w & (r < 0.5 * radius)]) - np.median(p[gas & (r > 1.3 * radius)]))
        speeds.append(math.sqrt((v[w] ** 2).mean()))
    ref = sigma / radius if dim == 2 else 2 * sigma / radius
    j = np.array(jumps)
    model = case.get("surface_tension", {}).get("model", "csf")
    print(f"{case['name']} ({model}): R = {radius * 1e3:.2f} mm = {radius / dp:.1f} d_p, "
          f"jump {j.mean():.3f} Pa (std {j.std():.3f}, {len(j)} snapshots), reference {ref:.3f} Pa, "
          f"error {100 * (j.mean() / ref - 1):+.1f}%, parasitic rms speed {np.mean(speeds):.4f} m/s")


if __name__ == "__main__":
    main()
