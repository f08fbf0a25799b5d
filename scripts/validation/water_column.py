#!/usr/bin/env python3
"""The column of the lower liquid that a bubble pulls up through a liquid/liquid interface
(seed Figs. 9-10; docs/validation/seed-cases.md): per snapshot, its cross-section by height
and its neck, the narrowest section between the interface and the column's top.

The column is the lower liquid's particles more than 2 d_p above its initial top (the
interface) and within `--radius` of the tank's vertical axis. In horizontal slabs of
`--slab` d_p, its area is (particles in the slab) x (volume per particle) / (slab thickness)
and its equivalent diameter d_eq = 2 sqrt(area / pi). The neck is the slab of least d_eq
below the column's top slab; a slab with no particle between the interface and the top means
the column is cut (pinched off), when at least --least particles lie above it (fewer are
strays of a broken film riding on the bubble's cap, and are left out of the column).

usage: scripts/.venv/bin/python scripts/validation/water_column.py RUN [--times 0.2,0.3,0.6]
       [--liquid water] [--radius 0.03] [--slab 2] [--least 10]
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run")
    ap.add_argument("--times", default="0.2,0.3,0.4,0.5,0.6")
    ap.add_argument("--liquid", default="water", help="the lower liquid's name in the case")
    ap.add_argument("--radius", type=float, default=0.03, help="distance from the axis [m]")
    ap.add_argument("--slab", type=float, default=2.0, help="slab thickness [d_p]")
    ap.add_argument("--least", type=int, default=10,
                    help="particles a piece above a gap needs to be a piece of the column")
    args = ap.parse_args()
    case = io.case(args.run)
    dp = io.spacing(case)
    liquid = io.fluid_index(case, args.liquid)
    vp = io.particle_volume(case)
    first = io.first_snapshot(args.run, ("position", "kind", "fluid"))
    x0, k0, f0 = first.position, first.kind, first.fluid
    lower = x0[(k0 == 0) & (f0 == liquid)]
    axis = np.array([0.5 * (x0[:, 0].min() + x0[:, 0].max()), 0.5 * (x0[:, 1].min() + x0[:, 1].max())])
    interface = lower[:, 2].max()
    dz = args.slab * dp
    print(f"{args.run}: {args.liquid} column above its initial top z = {interface * 1e3:.1f} mm, "
          f"within {args.radius * 1e3:.0f} mm of the axis, slabs of {dz * 1e3:.1f} mm; d_eq [mm]")
    for tt in [float(s) for s in args.times.split(",")]:
        h = io.nearest_snapshot(args.run, tt, ("position", "kind", "fluid"))
        z0 = interface + 2 * dp
        col = metrics.column_profile(h.position, h.kind, h.fluid, liquid, z0, axis,
                                     args.radius, dz, vp, least=args.least)
        if col is None:
            print(f"  t = {h.time:.3f} s: no column")
            continue
        deq, nb = 1e3 * col["deq"], len(col["counts"])
        neck = min(range(0, max(nb - 1, 1)), key=lambda b: deq[b])
        zc = lambda b: (z0 + (b + 0.5) * dz) * 1e3
        profile = " ".join(f"{zc(b):.0f}:{deq[b]:.1f}" for b in range(nb))
        state = (f"cut at z = {zc(col['cut']):.0f} mm" if col["cut"] is not None else
                 f"neck d_eq {deq[neck]:.1f} mm at z = {zc(neck):.0f} mm")
        print(f"  t = {h.time:.3f} s: top {col['top'] * 1e3:.0f} mm, {col['n']} particles, "
              f"{state}; widest {deq.max():.1f} mm at z = {zc(int(np.argmax(deq))):.0f} mm")
        print(f"    z:d_eq {profile}")


if __name__ == "__main__":
    main()
