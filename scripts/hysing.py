"""Hysing et al. (2009) test case 1 metrics of hysing_2d runs: the maximum rise velocity
V_max (mean vertical velocity of the bubble) and its time, and the centroid height y_c at
t = 3, against the reference of ../shared/reference/validation.md (TP2D).

usage: python3 scripts/hysing.py RUN_DIR [RUN_DIR ...]
"""
import csv
import sys
import tomllib
from pathlib import Path

V_MAX, T_VMAX, YC3 = 0.2417, 0.921, 1.0813

for run in sys.argv[1:]:
    run = Path(run)
    dp = tomllib.loads((run / "case.toml").read_text())["particles"]["spacing"]
    with open(run / "stats.csv") as f:
        rows = list(csv.DictReader(f))
    t = [float(r["time"]) for r in rows]
    v = [float(r["bubble_rise_velocity"]) for r in rows]
    y = [float(r["bubble_centroid_y"]) for r in rows]
    k = max(range(len(v)), key=lambda i: v[i])
    k3 = min(range(len(t)), key=lambda i: abs(t[i] - 3.0))
    print(f"h = 1/{1 / dp:.0f}: V_max {v[k]:.4f} at t = {t[k]:.3f} ({100 * (v[k] / V_MAX - 1):+.1f}%), "
          f"y_c({t[k3]:.2f}) = {y[k3]:.4f} ({100 * (y[k3] / YC3 - 1):+.1f}%)")
