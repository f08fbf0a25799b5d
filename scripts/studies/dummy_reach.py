"""Which wall and dummy particles a fluid particle ever reaches (issue 27, point 6: walls that
cost less): over the run's snapshots, the wall and dummy particles within r_e of some fluid
particle at least once. A dummy that none reaches enters only the rows of wall particles (their
number density and neighbour count), so a constant per wall particle could stand in for it.
Snapshots are sparse in time, so the counts are a lower bound of what a fluid particle reaches.
It then prints the dummies that no fluid particle within a margin of the domain's box can reach
(farther than r_e + margin from it), a bound that holds whatever the flow, and the fluid's
deepest point behind a face over the snapshots.

usage: scripts/.venv/bin/python scripts/studies/dummy_reach.py RUN [--every N]
"""
import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402


def offsets(dim):
    """The 3^dim cell offsets of a cell's neighbourhood."""
    return np.array(np.meshgrid(*[(-1, 0, 1)] * dim)).reshape(dim, -1).T


def reached_by(points, fluid, re, done):
    """Marks in `done` the points within re of a fluid particle (cells of edge re)."""
    cells = defaultdict(list)
    for i, key in enumerate(map(tuple, np.floor(fluid / re).astype(np.int64))):
        cells[key].append(i)
    cells = {k: np.array(v) for k, v in cells.items()}
    own = np.floor(points / re).astype(np.int64)
    around = offsets(points.shape[1])
    for n in np.where(~done)[0]:
        for off in around:
            idx = cells.get(tuple(own[n] + off))
            if idx is not None and (np.linalg.norm(fluid[idx] - points[n], axis=1) < re).any():
                done[n] = True
                break


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--every", type=int, default=1, help="every Nth snapshot")
    a = ap.parse_args()
    re = io.support_radius(io.case(a.run))
    walls = dummies = None
    for k, s in enumerate(io.snapshots(a.run, ("position", "kind"))):
        if k % a.every:
            continue
        if walls is None:
            wall_idx, dummy_idx = np.where(s.kind == io.WALL)[0], np.where(s.kind == io.DUMMY)[0]
            walls, dummies = np.zeros(len(wall_idx), bool), np.zeros(len(dummy_idx), bool)
        fluid = s.position[s.kind == io.FLUID]
        reached_by(s.position[wall_idx], fluid, re, walls)
        reached_by(s.position[dummy_idx], fluid, re, dummies)
    if walls is None:
        raise SystemExit(f"no snapshot in {a.run}")
    for name, got in (("wall", walls), ("dummy", dummies)):
        print(f"{name} particles: {len(got)}, within r_e of a fluid particle in some snapshot: "
              f"{got.sum()} ({100 * got.mean():.1f}%), never: {len(got) - got.sum()}")
    geometric(a.run, re)


def geometric(run, re):
    """The dummies that no fluid particle can reach while it stays within `margin` of the
    domain's box: farther than r_e + margin from the box. Unlike the counts above, a bound
    that holds whatever the flow does (given the margin); and the fluid's deepest point
    behind a face over the snapshots."""
    c = io.case(run)
    dp = io.spacing(c)
    lo, hi = np.array(c["domain"]["lo"]), np.array(c["domain"]["hi"])
    first = io.first_snapshot(run, ("position", "kind"))
    x = first.position
    d = x[first.kind == io.DUMMY]
    dist = np.linalg.norm(np.maximum(lo - d, 0) + np.maximum(d - hi, 0), axis=1)
    for m in (0.0, 0.1, 0.25, 0.5):
        n = int((dist > re + m * dp).sum())
        print(f"dummies farther than r_e + {m} d_p from the domain's box: {n} of {len(d)} "
              f"({100 * n / max(len(d), 1):.1f}%; {100 * n / len(x):.1f}% of the particles)")
    depth = max(max(float(np.max(lo - s.position[s.kind == io.FLUID])),
                    float(np.max(s.position[s.kind == io.FLUID] - hi)))
                for s in io.snapshots(run, ("position", "kind")))
    print(f"the fluid's deepest point behind a face of the box over the snapshots: "
          f"{depth / dp:.3f} d_p")


if __name__ == "__main__":
    main()
