"""Runs of one seed case at several spacings side by side (docs/validation/seed-cases.md): per time, the
water/oil area ratio A/A0, the bubble centroid's height, the water's and the oil's tops, the bubble's
width D_x and its aspect ratio D_x / D_z, from each run's stats.csv.

A quantity that none of the runs has (no water in the oil cases) is left out.

usage: python3 scripts/validation/seed_convergence.py RUN [RUN ...] [--times 0.05,0.1,0.15]
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics  # noqa: E402

args = [a for a in sys.argv[1:]]
times = [0.05, 0.1, 0.15]
if "--times" in args:
    k = args.index("--times")
    times = [float(t) for t in args[k + 1].split(",")]
    del args[k:k + 2]
cols = [("area_ratio_water_oil", "A/A0", 1.0, "{:.3f}"),
        ("bubble_centroid_z", "centroid z [mm]", 1e3, "{:.1f}"),
        ("max_height_water", "water top [mm]", 1e3, "{:.1f}"),
        ("max_height_oil", "oil top [mm]", 1e3, "{:.1f}"),
        ("bubble_width", "D_x [mm]", 1e3, "{:.1f}"),
        ("bubble_width/bubble_height", "D_x / D_z", 1.0, "{:.2f}")]
runs = []
for a in args:
    runs.append((io.spacing(io.case(a)), io.stats(a)))
print("| t [s] | quantity | " + " | ".join(f"d_p = {dp * 1e3:g} mm" for dp, _ in runs) + " |")
print("|---|---|" + "---|" * len(runs))
for t in times:
    for key, name, scale, fmt in cols:
        cells = []
        for _, s in runs:
            i = metrics.nearest(s["time"], t)
            keys = key.split("/")
            ok = abs(s["time"][i] - t) < 1e-3 and all(k in s for k in keys)
            if ok:
                v = s[keys[0]][i] / (s[keys[1]][i] if len(keys) > 1 else 1.0)
            cells.append(fmt.format(v * scale) if ok else "-")
        if any(c != "-" for c in cells):
            print(f"| {t:g} | {name} | " + " | ".join(cells) + " |")
