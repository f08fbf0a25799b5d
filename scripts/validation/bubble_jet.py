"""The jet of liquid under a rising bubble (docs/validation/seed-cases.md): per snapshot, the
gas body's centroid height and mean vertical velocity, and the mean and largest vertical
velocity of the liquid on the bubble's axis (within 6 mm of the vertical through the
centroid) in the 30 mm below the centroid.

usage: python3 scripts/validation/bubble_jet.py RUN [RUN ...] [--gas bubble] [--t1 0.12]
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--gas", default="bubble")
    ap.add_argument("--t1", type=float, default=0.12)
    a = ap.parse_args()
    print("| run | t [s] | centroid z [mm] | gas mean w [m/s] | liquid on the axis below: mean w, max w [m/s] |")
    print("|---|---|---|---|---|")
    for run in a.runs:
        c = io.case(run)
        g = io.fluid_index(c, a.gas)
        liquids = [k for k, f in enumerate(c["fluid"]) if f.get("gas", False) is not True]
        for s in io.snapshots(run, ("position", "velocity", "fluid", "kind"), t1=a.t1):
            x, v, fl, kind = s.position, s.velocity, s.fluid, s.kind
            d = x.shape[1]
            fluid = kind == io.FLUID
            gas = fluid & (fl == g)
            if not gas.any() or s.time == 0.0:
                continue
            cen = x[gas].mean(axis=0)
            r = np.sqrt(((x[:, : d - 1] - cen[: d - 1]) ** 2).sum(axis=1))
            liquid = fluid & np.isin(fl, liquids)
            below = liquid & (r < 0.006) & (x[:, d - 1] < cen[d - 1]) & (x[:, d - 1] > cen[d - 1] - 0.03)
            w = v[below, d - 1]
            jet = f"{w.mean():.3f}, {w.max():.3f}" if below.any() else "none"
            print(f"| {Path(run).name} | {s.time:.3f} | {cen[d - 1] * 1e3:.1f} | "
                  f"{v[gas, d - 1].mean():.3f} | {jet} |")


if __name__ == "__main__":
    main()
