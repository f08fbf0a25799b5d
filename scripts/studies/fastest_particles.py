"""Which particles are fast (docs/notes/2026-12-25-gas-and-the-step.md): per snapshot, each
fluid's largest and 99th-percentile speed; with --times, the fastest particles of one gas
fluid at those times, with their position against the gas body's centroid and how many of
their neighbours within r_e are of each fluid.

usage: python3 scripts/studies/fastest_particles.py RUN [--gas bubble] [--times 0.11,0.13]
       [--count 10]
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402

FIELDS = ("position", "velocity", "fluid")


def speeds_table(run, names):
    print("| t [s] | " + " | ".join(f"{n}: max, 99% [m/s]" for n in names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for s in io.snapshots(run, FIELDS):
        u = np.linalg.norm(s.velocity, axis=1)
        cells = []
        for k in range(len(names)):
            m = s.fluid == k
            cells.append(f"{u[m].max():.2f}, {np.percentile(u[m], 99):.2f}" if m.any() else "-")
        print(f"| {s.time:.3f} | " + " | ".join(cells) + " |")


def fastest(run, names, gas, t, count, re):
    s = io.nearest_snapshot(run, t, FIELDS)
    g = s.fluid == gas
    u = np.linalg.norm(s.velocity, axis=1)
    c = s.position[g].mean(axis=0)
    w = s.velocity[g].mean(axis=0)
    print(f"\nt = {s.time:.3f} s: {g.sum()} particles of {names[gas]}, centroid z "
          f"{1e3 * c[-1]:.1f} mm, mean vertical velocity {w[-1]:.2f} m/s, median speed "
          f"{np.median(u[g]):.2f} m/s")
    print("| speed [m/s] | above the centroid [mm] | off its axis [mm] | neighbours: "
          + ", ".join(names) + ", wall/dummy |")
    print("|---|---|---|---|")
    for i in np.where(g)[0][np.argsort(-u[g])[:count]]:
        near = np.linalg.norm(s.position - s.position[i], axis=1) < re
        near[i] = False
        counts = [int((s.fluid[near] == k).sum()) for k in range(len(names))]
        counts.append(int((s.fluid[near] < 0).sum()))
        d = s.position[i] - c
        print(f"| {u[i]:.2f} | {1e3 * d[-1]:.1f} | {1e3 * np.linalg.norm(d[:-1]):.1f} | "
              + ", ".join(map(str, counts)) + " |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--gas", default="bubble")
    ap.add_argument("--times", default="")
    ap.add_argument("--count", type=int, default=10)
    a = ap.parse_args()
    c = io.case(a.run)
    names = io.fluid_names(c)
    speeds_table(a.run, names)
    if a.times:
        re = io.support_radius(c)
        for t in (float(x) for x in a.times.split(",")):
            fastest(a.run, names, io.fluid_index(c, a.gas), t, a.count, re)


if __name__ == "__main__":
    main()
