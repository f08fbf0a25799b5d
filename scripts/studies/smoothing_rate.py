"""The gas smoothing's relaxation per second in a run, and the bubble at given times
(docs/notes/2026-12-25-gas-smoothing-rate.md).

From RUN/case.toml's `[gas_smoothing]` (coefficient eps, `dt` T if set) and stats.csv's
steps: the mean over the window [T0, T1] of the share taken per step divided by the step,
sum(eps min(dt / T, 1)) / (t_last - t_first), in 1/s (0 where the model is off); then, at
each of --times, the step, the bubble's centroid height and its height (stats.csv's
`bubble_centroid_<last axis>`, `bubble_height`) in mm.

usage: python3 scripts/studies/smoothing_rate.py RUN [--window 0.044,0.154]
       [--times 0.1,0.125,0.14]
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--window", default="0.044,0.154")
    ap.add_argument("--times", default="0.1,0.125,0.14")
    a = ap.parse_args()
    c = io.case(a.run)
    gs = c.get("gas_smoothing", {})
    on = gs.get("model", "off") != "off"
    eps = gs.get("coefficient", 0.1) if on else 0.0
    ref = gs.get("dt")
    s = io.stats(a.run)
    if not s:
        sys.exit(f"smoothing_rate: {a.run}/stats.csv has no row")
    t0, t1 = (float(x) for x in a.window.split(","))
    rows = [(t, dt) for t, dt in zip(s["time"], s["dt"]) if t0 <= t <= t1]
    name = Path(a.run).name
    if len(rows) < 2:
        print(f"{name}: fewer than two steps in [{t0}, {t1}] s")
    else:
        share = sum(eps * (min(dt / ref, 1.0) if ref else 1.0) for _, dt in rows)
        span = rows[-1][0] - rows[0][0]
        form = f"eps {eps} min(dt / {ref} s, 1)" if ref else f"eps {eps} per step"
        print(f"{name}: {form}; {len(rows)} steps in [{t0}, {t1}] s, "
              f"rate {share / span:.0f} per second")
    z = s[io.centroid_key(list(s))]
    for t in (float(x) for x in a.times.split(",")):
        i = min(range(len(s["time"])), key=lambda k: abs(s["time"][k] - t))
        print(f"  t = {s['time'][i]:.3f} s: step {int(s['step'][i])}, centroid {1000 * z[i]:.1f} mm, "
              f"height {1000 * s['bubble_height'][i]:.1f} mm")


if __name__ == "__main__":
    main()
