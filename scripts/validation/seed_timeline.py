#!/usr/bin/env python3
"""The water/oil seed case's headline as the paper draws it (Natsui et al. 2014, Figs. 10 and
12; docs/validation/seed-cases.md): A/A0 of the water/oil interface over time with the events
marked, and the water column's height H_w with the bubble's D_x and D_z.

Events, from stats.csv and the snapshots:
- the interface starts to move: A/A0 first above 1 + tol (paper 0.20 s);
- the water film around the bubble opens: oil/bubble interface particles above a tenth of the
  water/bubble ones (the paper's model ruptures it, Fig. 12 a; its experiment still shows the
  film at 0.35 and 0.50 s);
- the bubble's top reaches the oil surface (paper 0.45 s, Fig. 12 b, where A/A0 peaks);
- the column is first cut: a snapshot whose water column (scripts/validation/water_column.py)
  has an empty slab below its top, within the oil (below the oil's surface: water spread
  under the lid above it does not count), with at least --least particles above the gap
  (fewer are strays of a broken film on the bubble's cap, not a piece of the column);
- the peak of A/A0 and its value at the run's end (paper: about 1.20 once the drops settle).

usage: scripts/.venv/bin/python scripts/validation/seed_timeline.py RUN --surface 0.198
       [--png OUT.png] [--tol 0.02] [--radius 0.03] [--slab 2] [--least 10]
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics, plots  # noqa: E402

PAPER = {"interface starts to move": 0.20, "top reaches the oil surface": 0.45}
PAPER_FINAL = 1.20


def column_cut(run, liquid, radius, slab, surface, least):
    """The time of the first snapshot whose column is cut below the oil's surface, or None."""
    case = io.case(run)
    dp, vp = io.spacing(case), io.particle_volume(case)
    first = io.first_snapshot(run, ("position", "kind", "fluid"))
    x0 = first.position
    water = x0[(first.kind == 0) & (first.fluid == liquid)]
    axis = (0.5 * (x0[:, 0].min() + x0[:, 0].max()), 0.5 * (x0[:, 1].min() + x0[:, 1].max()))
    base = water[:, 2].max() + 2 * dp
    for h in io.snapshots(run, ("position", "kind", "fluid")):
        col = metrics.column_profile(h.position, h.kind, h.fluid, liquid, base, axis, radius,
                                     slab * dp, vp, ceiling=surface - dp, least=least)
        # A column at least 4 slabs tall, so that the first wisps above the interface
        # do not count as a cut.
        if col is not None and len(col["counts"]) >= 4 and col["cut"] is not None:
            return h.time
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run")
    ap.add_argument("--surface", type=float, required=True, help="the oil's surface [m]")
    ap.add_argument("--png", default="")
    ap.add_argument("--tol", type=float, default=0.02)
    ap.add_argument("--radius", type=float, default=0.03)
    ap.add_argument("--slab", type=float, default=2.0, help="column slab [d_p]")
    ap.add_argument("--least", type=int, default=10,
                    help="particles a piece above a gap needs to be a piece of the column")
    a = ap.parse_args()
    s = io.stats(a.run)
    t = s["time"]
    area = s["area_ratio_water_oil"]
    wb, ob = s["interface_water_bubble"], s["interface_oil_bubble"]
    k_film = next((i for i in range(len(t)) if ob[i] > 0.1 * wb[i] > 0), None)
    liquid = io.fluid_index(io.case(a.run), "water")
    events = {
        "interface starts to move": metrics.first_crossing(t, area, 1.0 + a.tol),
        "film opens": t[k_film] if k_film is not None else None,
        "top reaches the oil surface": metrics.first_crossing(t, s["bubble_top"], a.surface),
        "column first cut": column_cut(a.run, liquid, a.radius, a.slab, a.surface, a.least),
    }
    k_peak = int(np.argmax(area))
    print(f"{a.run}: run to t = {t[-1]:.3f} s")
    for name, tr in events.items():
        paper = PAPER.get(name)
        ref = f" (paper {paper:.2f} s, lag {paper - tr:+.3f} s)" if paper and tr else ""
        print(f"  {name}: " + (f"t = {tr:.3f} s{ref}" if tr is not None else "not by the end"))
    print(f"  A/A0 peaks at {area[k_peak]:.2f}, t = {t[k_peak]:.3f} s; at the end {area[-1]:.2f} "
          f"(paper: the peak at the bubble's arrival at the oil surface, about "
          f"{PAPER_FINAL:.2f} at the end)")
    if not a.png:
        return
    plt = plots.pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4))
    plots.time_series(ax[0], t, area, label="A/A0 water/oil", ylabel="A / A0", color="k")
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    for (name, tr), c in zip(events.items(), colours):
        if tr is not None:
            ax[0].axvline(tr, color=c, label=f"{name} ({tr:.3f} s)")
        if name in PAPER:
            ax[0].axvline(PAPER[name], color=c, ls="--", label=f"paper: {name}")
    ax[0].axhline(PAPER_FINAL, color="gray", ls=":", label="paper's final A/A0")
    ax[0].legend(fontsize=7)
    water_top = np.array(s["max_height_water"])
    h_w = water_top - water_top[0]
    plots.time_series(ax[1], t, 1e3 * h_w, label="H_w (water's top above its start)",
                      ylabel="[mm]")
    plots.time_series(ax[1], t, 1e3 * np.array(s["bubble_width"]), label="D_x (bubble)")
    plots.time_series(ax[1], t, 1e3 * np.array(s["bubble_height"]), label="D_z (bubble)")
    ax[1].legend(fontsize=7)
    fig.suptitle(Path(a.run).name)
    fig.tight_layout()
    plots.save(fig, a.png)


if __name__ == "__main__":
    main()
