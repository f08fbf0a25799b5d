"""Period of the mode-2 oscillation of a droplet run (cases/oscillating_2d.toml): the
difference of the water's extents along x and along the vertical over the snapshots, its
period from the times of its successive extrema, against Rayleigh/Lamb's
omega^2 = 6 sigma / (R^3 (rho_in + rho_out)) (2D).

usage: python3 scripts/oscillation.py RUN_DIR
"""
import glob
import math
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np

run = Path(sys.argv[1])
case = tomllib.loads((run / "case.toml").read_text())
fl = {f["name"]: f for f in case["fluid"]}
names = [f["name"] for f in case["fluid"]]
w, air = fl["water"], fl["air"]
dp = case["particles"]["spacing"]
t, a = [], []
for f in sorted(glob.glob(str(run / "snapshots" / "snap_*.h5"))):
    with h5py.File(f) as h:
        x = h["position"][:]
        m = h["fluid"][:] == names.index("water")
        t.append(float(h.attrs["time"]))
        a.append((x[m, 0].max() - x[m, 0].min()) - (x[m, -1].max() - x[m, -1].min()))
        n = m.sum()
R = math.sqrt(n * dp * dp * math.sqrt(3) / 2 / math.pi)
omega = math.sqrt(6 * w["surface_tension"] / (R ** 3 * (w["density"] + air["density"])))
ref = 2 * math.pi / omega
a = np.array(a)
# Extrema of the (smoothed) amplitude.
k = 3
s = np.convolve(a, np.ones(k) / k, mode="same")
ext = [i for i in range(k, len(s) - k) if (s[i] - s[i - 1]) * (s[i + 1] - s[i]) < 0]
te = [t[i] for i in ext]
half = np.diff(te)
print(f"R = {R * 1e3:.2f} mm, extrema at t = {', '.join(f'{x:.3f}' for x in te)} s")
if len(half) >= 1:
    period = 2 * float(np.mean(half))
    print(f"period {period:.4f} s (from {len(half)} half periods), Rayleigh {ref:.4f} s, "
          f"error {100 * (period / ref - 1):+.1f}%; amplitude {a[0] * 1e3:.2f} mm at t = 0")
else:
    print(f"no full half period found; Rayleigh {ref:.4f} s")
