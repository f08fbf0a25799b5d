"""Time-averaged pressure against depth for hydrostatic runs, against rho g (H - z).

usage: plot_hydrostatic.py OUT_DIR [OUT_DIR ...] --png FILE [--t0 1.0]

H is the centre height of the initial top particle layer, where p = 0 is imposed (as in
tests/validation.rs). Prints the relative error per layer below the top two layers.
"""
import argparse
import glob
import os
import tomllib

import h5py
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("dirs", nargs="+")
ap.add_argument("--png", required=True)
ap.add_argument("--t0", type=float, default=1.0)
a = ap.parse_args()

fig, ax = plt.subplots(figsize=(6, 6))
for d in a.dirs:
    case = tomllib.load(open(os.path.join(d, "case.toml"), "rb"))
    dp = case["particles"]["spacing"]
    dim = case["dim"]
    layer = dp * (np.sqrt(3) / 2 if dim == 2 else np.sqrt(2 / 3))
    rho = case["fluid"][0]["density"]
    g = abs(case["physics"]["gravity"][-1])
    files = sorted(glob.glob(os.path.join(d, "snapshots", "snap_*.h5")))
    with h5py.File(files[0]) as f:
        k = f["kind"][:]
        h = f["position"][:][k == 0, dim - 1].max()
    sums, cnts = {}, {}
    for fn in files:
        with h5py.File(fn) as f:
            if f.attrs["time"] < a.t0:
                continue
            k = f["kind"][:]
            z = f["position"][:][k == 0, dim - 1]
            p = f["pressure"][:][k == 0]
        b = np.floor((h - z) / layer + 0.5).astype(int)
        for bi in np.unique(b):
            m = b == bi
            sums[bi] = sums.get(bi, 0.0) + p[m].sum()
            cnts[bi] = cnts.get(bi, 0) + m.sum()
    bins = sorted(k for k in sums if k >= 0)
    depth = np.array([bi * layer for bi in bins])
    pm = np.array([sums[bi] / cnts[bi] for bi in bins])
    exact = rho * g * depth
    ax.plot(pm, -depth, "o", ms=3, label=f"{case['name']} (d_p = {dp} m)")
    ax.plot(exact, -depth, "k-", lw=0.8)
    print(f"{case['name']}: layer  depth[m]   p[Pa]   exact[Pa]  err")
    for bi, dd, pp, ee in zip(bins, depth, pm, exact):
        if bi >= 2:
            print(f"  {bi:4d}  {dd:8.4f}  {pp:9.2f}  {ee:9.2f}  {100 * (pp - ee) / ee:+6.2f}%")
ax.set_xlabel("time-averaged pressure [Pa]")
ax.set_ylabel("z - H [m]")
ax.set_title("hydrostatic pressure (line: rho g (H - z))")
ax.legend()
fig.tight_layout()
fig.savefig(a.png, dpi=110)
print(f"wrote {a.png}")
