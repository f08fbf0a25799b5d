"""What a Verlet list with a skin would buy the neighbour search of a run, from its stats.

usage: python3 scripts/perf/skin_estimate.py RUN [--search NS] [--filter NS] [--skins S,S,...]

A list built at radius r_e + s and reused while no particle has moved s / 2 since the build
stays exact (every pair within r_e is in it). RUN's stats.csv gives, step by step, the
largest displacement max_speed x dt; their sum since the last build bounds every particle's
displacement (LAMMPS's `neigh_modify check yes` criterion, taken on the fastest particle),
so the steps per build below are what the reuse would get. Each build costs the search at
the larger radius ((r_e + s) / r_e)^D the pairs, every step then filters those candidates
down to the pairs within r_e. Against today's search of NS ns per pair kept (--search, from
scripts/perf/bench's "ns/pair search") and a filter of at least NS ns per candidate
(--filter: the number-density pass, which walks each pair once and computes its distance,
is the floor), the ratio of the reused list's cost to today's search per step is

    ratio = growth / steps_per_build + growth x filter / search

below 1 where the list pays. Standard library only.
"""
import argparse
import csv
import tomllib
from pathlib import Path


def steps_per_build(disp, skin):
    """Steps per build over the displacement series disp (in d_p), skin in d_p."""
    builds, moved = 1, 0.0
    for d in disp:
        if 2.0 * (moved + d) > skin:
            builds += 1
            moved = 0.0
        moved += d
    return len(disp) / builds


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--search", type=float, default=13.3)
    ap.add_argument("--filter", type=float, default=8.9)
    ap.add_argument("--skins", default="0.1,0.2,0.3,0.5,0.75,1.0,1.5")
    a = ap.parse_args()
    case = tomllib.load(open(a.run / "case.toml", "rb"))
    dp = case["particles"]["spacing"]
    support = case["particles"].get("support", 2.1)
    dim = case["dim"]
    rows = list(csv.DictReader(open(a.run / "stats.csv")))[1:]
    disp = [float(r["max_speed"]) * float(r["dt"]) / dp for r in rows]
    disp.sort()
    med = disp[len(disp) // 2]
    disp = [float(r["max_speed"]) * float(r["dt"]) / dp for r in rows]
    print(f"{a.run}: {len(disp)} steps, d_p = {dp} m, r_e = {support} d_p; largest "
          f"displacement per step {med:.3f} d_p (median), {max(disp):.3f} (max)")
    print(f"search {a.search} ns per pair kept, filter {a.filter} ns per candidate")
    print("skin [d_p]  steps/build  candidates/pair  build share  filter share  ratio")
    for s in (float(x) for x in a.skins.split(",")):
        k = steps_per_build(disp, s)
        growth = ((support + s) / support) ** dim
        build = growth / k
        filt = growth * a.filter / a.search
        print(f"{s:10.2f}  {k:11.2f}  {growth:15.2f}  {build:11.2f}  {filt:12.2f}  "
              f"{build + filt:5.2f}")


if __name__ == "__main__":
    main()
