"""One row of the table of docs/validation/stability.md from a run of scripts/studies/stability: the outcome
(completed, or the diagnosis it stopped with), steps, time reached, the largest fluid speed,
the bubble's rise and the wall time.

usage: python3 scripts/studies/stability.py NAME DESCRIPTION RUN_DIR EXIT_CODE WALL_SECONDS
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402

name, what, run, rc, wall = sys.argv[1:6]
run = Path(run)
s = io.stats(run) if (run / "stats.csv").exists() else {}
outcome = "completed"
if rc != "0":
    log = Path(str(run) + ".log").read_text() if Path(str(run) + ".log").exists() else ""
    err = [l for l in log.splitlines() if l.startswith("Error:")]
    outcome = "stopped: " + (err[0][len("Error: "):] if err else f"exit code {rc}")
if s:
    t = s["time"][-1]
    steps = f"{s['step'][-1]:.0f}"
    vmax = max(s["max_speed"])
    key = "bubble_centroid_y"
    rise = f"{1e3 * (s[key][-1] - s[key][0]):.1f} mm" if key in s else "-"
    dts = sorted(s["dt"][1:]) or [0.0]
    dt = f"{dts[len(dts) // 2]:.2e}"
else:
    t, steps, vmax, rise, dt = 0.0, "0", 0.0, "-", "-"
print(f"| {name} | {what} | {outcome} | {steps} | {t:.4f} | {dt} | {vmax:.3f} | {rise} | {wall} |")
