"""Key figures of a seed-case run from stats.csv (docs/validation/seed-cases.md): when the
bubble's top reaches the liquid surface, its rise velocity, D_x / D_z, the liquids' maximum
heights, and the interface-area ratios.

usage: python3 scripts/validation/seed_metrics.py RUN_DIR [--surface Z]
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics  # noqa: E402

run = Path(sys.argv[1])
surface = float(sys.argv[sys.argv.index("--surface") + 1]) if "--surface" in sys.argv else None
s = io.stats(run)
t = s["time"]
top, zc, w, h, v = (s[k] for k in ("bubble_top", io.centroid_key(s), "bubble_width", "bubble_height",
                                   "bubble_rise_velocity"))
print(f"{run.name}: t = 0 .. {t[-1]:.3f} s, centroid {zc[0]:.4f} m at t = 0")
if surface is not None:
    k = next((i for i in range(len(t)) if top[i] >= surface), None)
    print(f"  bubble top reaches z = {surface} m at t = {t[k]:.3f} s" if k is not None else "  bubble top stays below the surface")
for tt in (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6):
    if tt > t[-1] + 1e-9:
        break
    k = metrics.nearest(t, tt)
    extra = "".join(f", {c[11:]} {s[c][k]:.3f}" for c in s if c.startswith("max_height_"))
    areas = "".join(f", A/A0 {c[11:]} {s[c][k]:.2f}" for c in s
                    if c.startswith("area_ratio_") and "bubble" not in c and "air" not in c)
    print(f"  t = {t[k]:.3f}: centroid {zc[k]:.4f}, top {top[k]:.4f}, D_x {w[k] * 1e3:.1f} mm, "
          f"D_z {h[k] * 1e3:.1f} mm, D_x/D_z {w[k] / h[k]:.2f}, rise {v[k]:.3f} m/s{extra}{areas}")
vm = max(range(len(v)), key=lambda i: v[i])
print(f"  max rise velocity {v[vm]:.3f} m/s at t = {t[vm]:.3f} s")
