"""Whether the liquid film between a gas body and an outer liquid is still there, from a run's
snapshots (docs/validation/seed-cases.md, "The water film"; src/film.rs).

The stats' interface counts see a gas particle and an oil particle as neighbours within
r_e = 2.1 d_p, that is across a film one particle thick: they cannot tell an intact film of one
layer from a ruptured one. Here a gas particle is in bare contact with the outer liquid when a
particle of it lies within 1.5 d_p (next to it, with no layer between), and on the body's
surface when any liquid particle does. The film is open once a tenth of the surface is in bare
contact. The film's particles are counted as `[[film]]` finds them (src/film.rs): particles
of the film's liquid with gas and outside liquid within r_e whose w-weighted mean offsets point
away from each other.

usage: scripts/.venv/bin/python scripts/validation/film_contact.py RUN... [--gas bubble]
       [--outside oil] [--film water] [--every N] [--angles]
  prints, per snapshot, the time, the gas surface particles, those in bare contact, their
  share and the film's particles; then the first time the share exceeds 0.1. With
  --angles, also where on the gas body the bare contact is: the surface and bare-contact
  particles in polar bins of 30 degrees about the body's centroid (0 = up), and the body's
  reach at its top (the largest distance from the centroid within 30 degrees of the
  vertical) and at its equator (60-120 degrees), over its equivalent radius R.
"""
import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402

OPEN = 0.1  # share of the gas surface in bare contact at which the film is open
REACH = 1.5  # bare contact and surface: another particle within this many d_p


def contact(snap, gas, outside, dp, masks=False):
    """(surface, bare) counts of the gas body's particles in one snapshot (with `masks`,
    the two masks over the body's particles)."""
    import numpy as np
    fl, pos = snap.fluid, snap.position
    g = pos[fl == gas]
    if len(g) == 0:
        return (np.zeros(0, bool), np.zeros(0, bool)) if masks else (0, 0)
    liquid = (fl >= 0) & (fl != gas) & (snap.kind == io.FLUID)
    lo, hi = g.min(axis=0) - 2 * dp, g.max(axis=0) + 2 * dp
    near = liquid & np.all((pos >= lo) & (pos <= hi), axis=1)
    lp, lf = pos[near], fl[near]
    reach2 = (REACH * dp) ** 2
    surface = np.zeros(len(g), bool)
    bare = np.zeros(len(g), bool)
    for s in range(0, len(g), 256):
        d2 = ((g[s:s + 256, None, :] - lp[None, :, :]) ** 2).sum(axis=2)
        close = d2 < reach2
        surface[s:s + 256] = close.any(axis=1)
        bare[s:s + 256] = (close & (lf == outside)[None, :]).any(axis=1)
    if masks:
        return surface, bare
    return int(surface.sum()), int(bare.sum())


def where(snap, gas, outside, dp, volume):
    """Bare contact by polar angle about the gas body's centroid, and its reach over R."""
    import numpy as np
    fl, pos = snap.fluid, snap.position
    g = pos[fl == gas]
    if len(g) == 0:
        return None
    d = g - g.mean(axis=0)
    r = np.linalg.norm(d, axis=1)
    theta = np.degrees(np.arccos(np.clip(d[:, -1] / np.maximum(r, 1e-300), -1.0, 1.0)))
    radius = (len(g) * volume * 3 / (4 * np.pi)) ** (1 / 3) if g.shape[1] == 3 else \
        math.sqrt(len(g) * volume / math.pi)
    surface, bare = contact(snap, gas, outside, dp, masks=True)
    bins = [(a, a + 30) for a in range(0, 180, 30)]
    counts = [(int((surface & (theta >= lo) & (theta < hi)).sum()),
               int((bare & (theta >= lo) & (theta < hi)).sum())) for lo, hi in bins]
    top = r[theta < 30].max() / radius if (theta < 30).any() else 0.0
    side = (theta > 60) & (theta < 120)
    equator = r[side].max() / radius if side.any() else 0.0
    return counts, top, equator


def film_particles(snap, film, gas, outside, re):
    """Particles of `film` with `gas` and `outside` within re on opposite sides."""
    import numpy as np
    fl, pos = snap.fluid, snap.position
    g = pos[fl == gas]
    if len(g) == 0:
        return 0
    lo, hi = g.min(axis=0) - re, g.max(axis=0) + re
    box = np.all((pos >= lo) & (pos <= hi), axis=1) & (snap.kind == io.FLUID)
    w, o = pos[box & (fl == film)], pos[box & (fl == outside)]
    count = 0
    for s in range(0, len(w), 256):
        x = w[s:s + 256, None, :]
        offsets = []
        for other in (g, o):
            d = other[None, :, :] - x
            r = np.sqrt((d ** 2).sum(axis=2))
            wt = np.where((r < re) & (r > 0), re / np.maximum(r, 1e-300) - 1, 0.0)
            offsets.append(((d * wt[:, :, None]).sum(axis=1), wt.sum(axis=1)))
        (cg, wg), (co, wo) = offsets
        count += int(((wg > 0) & (wo > 0) & ((cg * co).sum(axis=1) < 0)).sum())
    return count


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--gas", default="bubble")
    ap.add_argument("--outside", default="oil")
    ap.add_argument("--film", default="water", help="the film's liquid")
    ap.add_argument("--every", type=int, default=1, help="every N-th snapshot")
    ap.add_argument("--angles", action="store_true",
                    help="where the bare contact is, by polar angle, and the body's reach")
    a = ap.parse_args()
    for run in a.runs:
        c = io.case(Path(run))
        dp = io.spacing(c)
        gas, outside = io.fluid_index(c, a.gas), io.fluid_index(c, a.outside)
        film, re = io.fluid_index(c, a.film), io.support_radius(c)
        print(f"{Path(run).name}: gas {a.gas}, outside {a.outside}, d_p = {dp * 1e3:g} mm")
        print(f"  time [s]  surface  bare  share  film ({a.film})")
        opened = None
        paths = io.snapshot_paths(run)
        for k, p in enumerate(paths):
            if k % a.every and k != len(paths) - 1:
                continue
            snap = io.Snapshot(p, ("position", "fluid", "kind"))
            surf, bare = contact(snap, gas, outside, dp)
            share = bare / surf if surf else 0.0
            nf = film_particles(snap, film, gas, outside, re)
            print(f"  {snap.time:8.3f}  {surf:7d}  {bare:4d}  {share:5.3f}  {nf:5d}")
            if a.angles:
                w = where(snap, gas, outside, dp, io.particle_volume(c))
                if w is not None:
                    counts, top, equator = w
                    text = "  ".join(f"{lo}-{lo + 30}: {b}/{n}"
                                     for (n, b), lo in zip(counts, range(0, 180, 30)))
                    print(f"            bare/surface by angle {text}; reach at the top "
                          f"{top:.2f} R, at the equator {equator:.2f} R")
            if opened is None and share > OPEN:
                opened = snap.time
        when = f"t = {opened:.3f} s" if opened is not None else "not by the last snapshot"
        print(f"  the film is open (bare contact > {OPEN:g} of the surface): {when}")


main()
