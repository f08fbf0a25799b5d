"""The seed cases' events against the paper's timeline (docs/validation/seed-cases.md,
"Geometry from the timeline").

The paper gives the times of events, not the tank: the bubble starts to deform the water/oil
interface at t = 0.20 s and reaches the oil surface at 0.45 s; in the oils it reaches the
liquid surface at 0.20 s. For each run this prints when the same events happen in it and the
lag of the paper's time behind the run's. One lag for every event means the depths fit the
timeline and the paper's clock starts that much before its bubble leaves the cup.

usage: python3 scripts/validation/seed_geometry.py RUN:SURFACE[:INTERFACE] ... [--tol 0.02]
  SURFACE    the liquid surface [m] (the oil's in the water/oil case)
  INTERFACE  the water/oil interface [m]; the interface "starts to move" when A/A0 first
             exceeds 1 + tol. With it the time the water film around the bubble opens is
             printed too (not a timed event of the paper's model: its experiment still shows
             the film at 0.35 and 0.50 s)
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics  # noqa: E402

PAPER_DEFORM = 0.20  # water/oil interface starts to deform [s]
PAPER_ARRIVAL_WATER_OIL = 0.45  # bubble reaches the oil surface [s]
PAPER_ARRIVAL_OIL = 0.20  # in the oils, the bubble reaches the surface [s]


args = [a for a in sys.argv[1:] if not a.startswith("--")]
tol = float(sys.argv[sys.argv.index("--tol") + 1]) if "--tol" in sys.argv else 0.02
if "--tol" in sys.argv:
    args.remove(sys.argv[sys.argv.index("--tol") + 1])
if not args:
    raise SystemExit(__doc__)
lags = []
for spec in args:
    run, *levels = spec.split(":")
    s = io.stats(Path(run))
    t, top = s["time"], s["bubble_top"]
    surface = float(levels[0])
    print(f"{Path(run).name}: release centroid {s[io.centroid_key(s)][0]:.4f} m, run to "
          f"t = {t[-1]:.3f} s")
    events = []
    if len(levels) > 1:
        area = next(s[c] for c in s if c.startswith("area_ratio_") and "bubble" not in c
                    and "air" not in c)
        events.append((f"interface starts to move (A/A0 > {1 + tol:g})",
                       metrics.first_crossing(t, area, 1.0 + tol), PAPER_DEFORM))
        events.append((f"top reaches the oil surface z = {surface} m",
                       metrics.first_crossing(t, top, surface), PAPER_ARRIVAL_WATER_OIL))
    else:
        events.append((f"top reaches the surface z = {surface} m",
                       metrics.first_crossing(t, top, surface), PAPER_ARRIVAL_OIL))
    if len(levels) > 1 and "interface_oil_bubble" in s:
        # The water film between the bubble and the oil: open once the bubble's gas
        # touches the oil over a tenth of its interface with the water.
        wb, ob = s["interface_water_bubble"], s["interface_oil_bubble"]
        k = next((i for i in range(len(t)) if ob[i] > 0.1 * wb[i] > 0), None)
        opened = f"t = {t[k]:.3f} s" if k is not None else "not by the run's end"
        print(f"  the water film around the bubble opens (oil/bubble pairs > 0.1 x "
              f"water/bubble): {opened} (the experiment still shows it at 0.35 and 0.50 s)")
    for name, tr, tp in events:
        if tr is None:
            print(f"  {name}: not by the run's end (paper {tp:.2f} s)")
            continue
        lags.append(tp - tr)
        print(f"  {name}: t = {tr:.3f} s (paper {tp:.2f} s, lag {tp - tr:+.3f} s)")
if lags:
    print(f"lags: {', '.join(f'{v:+.3f}' for v in lags)} s; mean {sum(lags) / len(lags):+.3f} s, "
          f"spread {max(lags) - min(lags):.3f} s")
