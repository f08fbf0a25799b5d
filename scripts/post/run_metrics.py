"""Metrics of finished runs, standard library only (used by scripts/studies/variants).

usage: python3 scripts/post/run_metrics.py front OUT_DIR      dam-break front error vs Koshizuka & Oka
       python3 scripts/post/run_metrics.py rest OUT_DIR [W]   max fluid speed per W s (0.25) of a tank at rest
"""
import csv
import math
import sys
import tomllib
from pathlib import Path

L, G = 0.146, 9.81
DATA = [(0.381, 1.111), (0.769, 1.252), (1.153, 1.505), (1.537, 1.892), (1.935, 2.241),
        (2.323, 2.615), (2.719, 3.003)]


def rows(d):
    with open(Path(d) / "stats.csv") as f:
        return list(csv.DictReader(f))


def front(d):
    dp = tomllib.loads((Path(d) / "case.toml").read_text())["particles"]["spacing"]
    r = rows(d)
    t = [float(x["time"]) * math.sqrt(2 * G / L) for x in r]
    z = [(float(x["fluid_max_x"]) + dp / 2) / L for x in r]
    errs = []
    for tt, zz in DATA:
        k = min(range(len(t)), key=lambda i: abs(t[i] - tt))
        errs.append(100 * (z[k] - zz) / zz)
    worst = max(errs, key=abs)
    print(f"{d}: worst {worst:+.1f}% | " + " ".join(f"{e:+.1f}" for e in errs))


def rest(d, window="0.25"):
    r = rows(d)
    w = float(window)
    out, edge = [], w
    vmax = 0.0
    for x in r:
        vmax = max(vmax, float(x["max_speed"]))
        if float(x["time"]) >= edge - 1e-12:
            out.append(f"{vmax:.3g}")
            vmax, edge = 0.0, edge + w
    end = float(r[-1]["time"])
    print(f"{d}: ran to t = {end:.3f} s; max speed [m/s] per {w:g} s: " + " ".join(out))


if __name__ == "__main__":
    {"front": front, "rest": rest}[sys.argv[1]](*sys.argv[2:])
