#!/usr/bin/env python3
"""Spurious currents of a case at rest (docs/validation/seed-cases.md, "Where the spacings
part"): per fluid, the median, 99th percentile and largest particle speed, each averaged
over the snapshots from --t0 on.

A gas bubble at rest in water, zero gravity, at three spacings:
  for dp in 0.001 0.0005 0.00025; do mpsflow run cases/laplace_2d.toml --out bub_$dp \
    --set region.0.fluid=water --set region.1.fluid=air --set fluid.1.viscosity=8.93e-7 \
    --set particles.spacing=$dp --set time.end=0.1 --set output.interval=0.01; done

usage: scripts/.venv/bin/python scripts/validation/spurious_currents.py RUN ... [--t0 0.05]
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--t0", type=float, default=0.05)
    a = ap.parse_args()
    print("| run | d_p [mm] | fluid | median [mm/s] | 99th percentile [mm/s] | largest [mm/s] |")
    print("|---|---|---|---|---|---|")
    for run in a.runs:
        c = io.case(run)
        names = io.fluid_names(c)
        rows = []
        for s in io.snapshots(run, ("velocity", "kind", "fluid"), t0=a.t0):
            sp = np.linalg.norm(s.velocity, axis=1)
            row = []
            for f in range(len(names)):
                v = sp[(s.kind == 0) & (s.fluid == f)]
                row += [np.median(v), np.percentile(v, 99), v.max()] if len(v) else [0.0] * 3
            rows.append(row)
        if not rows:
            print(f"| {Path(run).name} | no snapshot from t = {a.t0} s |")
            continue
        m = 1e3 * np.array(rows).mean(axis=0)
        for k, name in enumerate(names):
            print(f"| {Path(run).name} | {io.spacing(c) * 1e3:g} | {name} | {m[3 * k]:.2f} | "
                  f"{m[3 * k + 1]:.1f} | {m[3 * k + 2]:.1f} |")


if __name__ == "__main__":
    main()
