"""Metrics of finished runs, standard library only (used by scripts/studies/variants,
scripts/studies/timestep, scripts/validation/validate and scripts/validation/layers_at_rest).

usage: python3 scripts/post/run_metrics.py front OUT_DIR      dam-break front error vs Koshizuka & Oka
       python3 scripts/post/run_metrics.py rest OUT_DIR [W]   max fluid speed per W s (0.25) of a tank at rest
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics  # noqa: E402


def front(d):
    errs = metrics.dam_front_errors(d)
    worst = max(errs, key=abs)
    print(f"{d}: worst {worst:+.1f}% | " + " ".join(f"{e:+.1f}" for e in errs))


def rest(d, window="0.25"):
    s = io.stats(d)
    w = float(window)
    out = [f"{v:.3g}" for v in metrics.max_speed_per_window(s, w)]
    print(f"{d}: ran to t = {s['time'][-1]:.3f} s; max speed [m/s] per {w:g} s: " + " ".join(out))


if __name__ == "__main__":
    {"front": front, "rest": rest}[sys.argv[1]](*sys.argv[2:])
