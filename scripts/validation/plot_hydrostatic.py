"""Time-averaged pressure against depth for hydrostatic runs, against rho g (H - z).

usage: scripts/.venv/bin/python scripts/validation/plot_hydrostatic.py OUT_DIR [OUT_DIR ...] --png FILE [--t0 1.0] [--rows 8] [--history N]

H is the centre height of the initial top particle layer, where p = 0 is imposed (as in
tests/validation.rs). Prints the relative error per layer below the top two layers, and, for
the top --rows rows of the initial lattice (particles followed by id), their mean height
against the initial one, the spacing to the next row and their mean pressure (all averaged
over t >= t0). With --history N, also every N-th snapshot: the mean displacement of the top
two initial rows, the share of each at p = 0 (Dirichlet), and the fastest fluid particles'
depth below H and distance to the nearest side of the initial fluid box, with the rms speed.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, plots  # noqa: E402

plt = plots.pyplot()

ap = argparse.ArgumentParser()
ap.add_argument("dirs", nargs="+")
ap.add_argument("--png", required=True)
ap.add_argument("--t0", type=float, default=1.0)
ap.add_argument("--rows", type=int, default=8)
ap.add_argument("--history", type=int, default=0)
a = ap.parse_args()

fig, ax = plt.subplots(figsize=(6, 6))
for d in a.dirs:
    case = io.case(d)
    dp = io.spacing(case)
    dim = case["dim"]
    layer = io.layer_height(case)
    rho = case["fluid"][0]["density"]
    g = io.gravity(case)
    files = io.snapshot_paths(d)
    f = io.Snapshot(files[0], ("position", "kind", "id"))
    fluid0 = f.kind == io.FLUID
    z0 = f.position[fluid0, dim - 1]
    ids0 = f.id[fluid0]
    h = z0.max()
    box_lo = f.position[fluid0].min(axis=0)
    box_hi = f.position[fluid0].max(axis=0)
    # Initial row of each fluid particle, counted from the top.
    row0 = np.floor((h - z0) / layer + 0.5).astype(int)
    row_of = dict(zip(ids0.tolist(), row0.tolist()))
    nrow = a.rows + 1
    rz, rp, rc = np.zeros(nrow), np.zeros(nrow), np.zeros(nrow)
    sums, cnts = {}, {}
    for f in io.snapshots(d, ("position", "pressure", "kind", "id"), t0=a.t0):
        m = f.kind == io.FLUID
        z, p, ids = f.position[m, dim - 1], f.pressure[m], f.id[m]
        r = np.array([row_of.get(i, nrow) for i in ids.tolist()])
        m = r < nrow
        np.add.at(rz, r[m], z[m])
        np.add.at(rp, r[m], p[m])
        np.add.at(rc, r[m], 1)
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
    if a.history > 0:
        print(f"{case['name']}: history (rows from the top; depths and distances in d_p)")
        for fn in files[:: a.history]:
            f = io.Snapshot(fn)
            m = f.kind == io.FLUID
            t, x, v, p, ids = f.time, f.position[m], f.velocity[m], f.pressure[m], f.id[m]
            r = np.array([row_of.get(i, -1) for i in ids.tolist()])
            cells = []
            for i in (0, 1):
                m = r == i
                cells.append(f"row {i}: dz {(x[m, -1] - (h - i * layer)).mean() / dp:+.3f}, "
                             f"p = 0 {100 * (p[m] == 0).mean():3.0f}%")
            s = np.linalg.norm(v, axis=1)
            fast = np.argsort(-s)[:5]
            side = np.min(np.concatenate([x[:, : dim - 1] - box_lo[: dim - 1],
                                          box_hi[: dim - 1] - x[:, : dim - 1]], axis=1), axis=1)
            print(f"  t = {t:5.2f}  " + "; ".join(cells)
                  + f"; fastest {s[fast[0]]:.3f} m/s, depth {np.round((h - x[fast, -1]) / dp, 1)},"
                  f" side distance {np.round(side[fast] / dp, 1)}; rms {np.sqrt((s ** 2).mean()):.4f}")
    zr = rz / np.maximum(rc, 1)
    print(f"{case['name']}: initial rows from the top (t >= {a.t0} s, d_p = {dp} m)")
    print("   row  dz[d_p]  spacing to next[d_p]  p[Pa]  p step[Pa] (rho g row = "
          f"{rho * g * layer:.2f})")
    for i in range(a.rows):
        z_init = h - i * layer
        step = rp[i + 1] / rc[i + 1] - rp[i] / rc[i]
        print(f"  {i:4d}  {(zr[i] - z_init) / dp:+7.3f}  {(zr[i] - zr[i + 1]) / dp:8.3f}"
              f"  {rp[i] / rc[i]:9.2f}  {step:8.2f}")
ax.set_xlabel("time-averaged pressure [Pa]")
ax.set_ylabel("z - H [m]")
ax.set_title("hydrostatic pressure (line: rho g (H - z))")
ax.legend()
fig.tight_layout()
plots.save(fig, a.png)
