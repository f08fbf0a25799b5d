"""One row of the table of docs/stability.md from a run of scripts/studies/stability: the outcome
(completed, or the diagnosis it stopped with), steps, time reached, the largest fluid speed,
the bubble's rise and the wall time.

usage: python3 scripts/studies/stability.py NAME DESCRIPTION RUN_DIR EXIT_CODE WALL_SECONDS
"""
import csv
import sys
from pathlib import Path

name, what, run, rc, wall = sys.argv[1:6]
run = Path(run)
rows = []
if (run / "stats.csv").exists():
    with open(run / "stats.csv") as f:
        rows = list(csv.DictReader(f))
outcome = "completed"
if rc != "0":
    log = Path(str(run) + ".log").read_text() if Path(str(run) + ".log").exists() else ""
    err = [l for l in log.splitlines() if l.startswith("Error:")]
    outcome = "stopped: " + (err[0][len("Error: "):] if err else f"exit code {rc}")
if rows:
    t = float(rows[-1]["time"])
    steps = rows[-1]["step"]
    vmax = max(float(r["max_speed"]) for r in rows)
    key = "bubble_centroid_y"
    rise = f"{1e3 * (float(rows[-1][key]) - float(rows[0][key])):.1f} mm" if key in rows[0] else "-"
    dts = sorted(float(r["dt"]) for r in rows[1:]) or [0.0]
    dt = f"{dts[len(dts) // 2]:.2e}"
else:
    t, steps, vmax, rise, dt = 0.0, "0", 0.0, "-", "-"
print(f"| {name} | {what} | {outcome} | {steps} | {t:.4f} | {dt} | {vmax:.3f} | {rise} | {wall} |")
