"""Growth of the largest speed per step of runs that differ in the time step: for each run
the largest speed (`max_speed` in stats.csv) every EVERY steps and its growth factor over
each EVERY steps, so that a growth made per step (the same factor per step whatever dt)
tells itself from one made per unit of time; then, from the run's last snapshot, its
fastest particles and the spread of the pressure of one fluid within BAND of each side
wall against the middle of the domain (docs/validation/seed-cases.md, seed cases, "The time step is").

usage: scripts/.venv/bin/python scripts/studies/step_growth.py [--every N] [--fluid NAME] [--band M] [--all] RUN [RUN ...]

With --all, the three fastest particles of every snapshot, not only of the last.
"""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402

args = sys.argv[1:]
opts = {"--every": "100", "--fluid": "oil", "--band": "0.005"}
runs = []
every_snapshot = False
while args:
    a = args.pop(0)
    if a == "--all":
        every_snapshot = True
    elif a in opts:
        opts[a] = args.pop(0)
    else:
        runs.append(Path(a))
every, fluid, band = int(opts["--every"]), opts["--fluid"], float(opts["--band"])
for run in runs:
    case = io.case(run)
    names = io.fluid_names(case)
    rows = io.stats_rows(run)
    pick = [r for r in rows if int(r["step"]) % every == 0]
    dt = float(rows[-1]["dt"])
    speeds = [float(r["max_speed"]) for r in pick]
    print(f"{run}: dt {dt:.1e} s, largest speed [m/s] every {every} steps: "
          + " ".join(f"{int(r['step'])}:{s:.4f}" for r, s in zip(pick, speeds)))
    growth = [b / a for a, b in zip(speeds[1:], speeds[2:]) if a > 0]
    print(f"  growth per {every} steps (from step {every}): " + " ".join(f"x{g:.2f}" for g in growth))
    snaps = io.snapshot_paths(run)
    if every_snapshot:
        for f in snaps[1:]:
            h = io.Snapshot(f, ("position", "velocity", "fluid"))
            x, u, fl, t = h.position, h.velocity, h.fluid, h.time
            s = np.linalg.norm(u, axis=1)
            print(f"  t = {t:.4f} s: " + "; ".join(
                f"{names[fl[i]] if fl[i] >= 0 else 'wall'} {s[i]:.2f} m/s at ("
                + ", ".join(f"{v * 1e3:.1f}" for v in x[i]) + ") mm" for i in np.argsort(-s)[:3]))
    h = io.Snapshot(snaps[-1], ("position", "velocity", "pressure", "fluid"))
    x, u, p, fl, t = h.position, h.velocity, h.pressure, h.fluid, h.time
    lo, hi = np.array(case["domain"]["lo"]), np.array(case["domain"]["hi"])
    s = np.linalg.norm(u, axis=1)
    print(f"  at t = {t:.4f} s the fastest particles:")
    for i in np.argsort(-s)[:4]:
        pos = ", ".join(f"{v * 1e3:.1f}" for v in x[i])
        print(f"    {names[fl[i]] if fl[i] >= 0 else 'wall'} at ({pos}) mm, {s[i]:.3f} m/s, p {p[i]:.1f} Pa")
    m = fl == names.index(fluid)
    d = x.shape[1]
    parts = []
    for k in range(d - 1):
        for side, near in (("-", x[:, k] < lo[k] + band), ("+", x[:, k] > hi[k] - band)):
            sel = m & near
            if sel.any():
                parts.append(f"{side}{'xyz'[k]} wall {p[sel].std():.1f}")
    mid = m & np.all([(x[:, k] > lo[k] + 0.25 * (hi[k] - lo[k])) & (x[:, k] < hi[k] - 0.25 * (hi[k] - lo[k]))
                      for k in range(d - 1)], axis=0)
    parts.append(f"middle {p[mid].std():.1f}")
    print(f"  std of the {fluid}'s pressure [Pa] within {band * 1e3:.0f} mm of: " + ", ".join(parts))
