"""Figures shared by several scripts. Standard library only, except where a function takes
numpy arrays (droplet_jump)."""
import bisect
import math
import statistics

from . import io

# --- dam break (Koshizuka & Oka 1996): Z = (x_front + d_p/2) / L against T = t sqrt(2g/L) ----
DAM_L, DAM_G = 0.146, 9.81
DAM_T = [0, 0.381, 0.769, 1.153, 1.537, 1.935, 2.323, 2.719, 3.096]
DAM_Z = [1.0, 1.111, 1.252, 1.505, 1.892, 2.241, 2.615, 3.003, 3.624]

# --- Hysing et al. (2009) test case 1, TP2D reference ---------------------------------------
HYSING_V_MAX, HYSING_T_VMAX = 0.2417, 0.921
HYSING_YC3 = 1.0813
HYSING_C_MIN, HYSING_T_CMIN = 0.9013, 1.900


def nearest(times, t):
    """Index of the entry of `times` nearest t."""
    return min(range(len(times)), key=lambda i: abs(times[i] - t))


def at(columns, key, t):
    """The value of stats column KEY at the row nearest time t (columns: io.stats)."""
    return columns[key][nearest(columns["time"], t)]


def interpolated(times, values, t):
    """`values` at time t, linear between the rows around it; None past the last row."""
    if not times or t > times[-1] + 1e-12:
        return None
    k = min(max(bisect.bisect_left(times, t), 1), len(times) - 1)
    t0, t1 = times[k - 1], times[k]
    f = (t - t0) / (t1 - t0) if t1 > t0 else 1.0
    return values[k - 1] + f * (values[k] - values[k - 1])


def first_at_or_after(times, values, t):
    """The value of the first row with time >= t (the last row past the end)."""
    return values[min(bisect.bisect_left(times, t), len(times) - 1)]


def first_crossing(times, values, level):
    """First time `values` reaches `level`, interpolated between rows; None if never."""
    for i in range(1, len(times)):
        if values[i] >= level:
            dv = values[i] - values[i - 1]
            a = (level - values[i - 1]) / dv if dv != 0 else 0.0
            return times[i - 1] + a * (times[i] - times[i - 1])
    return None


def dam_front(run):
    """(T, Z) of a dam-break run from its stats.csv (lists)."""
    dp = io.spacing(io.case(run))
    s = io.stats(run)
    scale = math.sqrt(2 * DAM_G / DAM_L)
    return ([t * scale for t in s["time"]],
            [(x + dp / 2) / DAM_L for x in s["fluid_max_x"]])


def dam_front_errors(run, points=range(1, 8)):
    """Relative errors [%] of Z at the tabulated T (the nearest stats row) of the points
    DAM_T[k] for k in `points` (by default T = 0.381 .. 2.719)."""
    t, z = dam_front(run)
    out = []
    for k in points:
        i = nearest(t, DAM_T[k])
        out.append(100 * (z[i] - DAM_Z[k]) / DAM_Z[k])
    return out


def max_speed_per_window(columns, window=0.25):
    """The largest max_speed within each window of `window` s (stats columns)."""
    out, edge, vmax = [], window, 0.0
    for t, v in zip(columns["time"], columns["max_speed"]):
        vmax = max(vmax, v)
        if t >= edge - 1e-12:
            out.append(vmax)
            vmax, edge = 0.0, edge + window
    return out


def equivalent_radius(n, volume_per_particle, dim):
    """Radius of the disc (2D) or sphere (3D) of n particles' volume."""
    vol = n * volume_per_particle
    return math.sqrt(vol / math.pi) if dim == 2 else (3 * vol / (4 * math.pi)) ** (1 / 3)


def droplet_jump(dist, pressure, inside, outside, radius):
    """Laplace pressure jump of a droplet: the median pressure of `inside` particles within
    R/2 of its centre minus that of `outside` particles beyond 1.3 R (numpy arrays; dist is
    each particle's distance from the centre)."""
    import numpy as np
    return (np.median(pressure[inside & (dist < 0.5 * radius)])
            - np.median(pressure[outside & (dist > 1.3 * radius)]))


def pct(value, reference):
    """Relative error in percent."""
    return 100 * (value / reference - 1)


# --- summaries --------------------------------------------------------------------------------

# The figures of a run's summary.toml compared by the A/B tool and the benchmark table:
# (label, key of io.figure, format).
STEP_FIGURES = [
    ("total", "us.total", "{:.3f}"),
    ("per fluid", "per_fluid", "{:.3f}"),
    ("non-pressure", "us.non_pressure", "{:.3f}"),
    ("explicit forces", "us.explicit", "{:.3f}"),
    ("neighbour search", "us.search", "{:.3f}"),
    ("collision", "us.collision", "{:.3f}"),
    ("number density", "us.density", "{:.3f}"),
    ("PPE assembly", "us.assembly", "{:.3f}"),
    ("CG solve", "us.cg", "{:.3f}"),
    ("correction", "us.correct", "{:.3f}"),
    ("halo", "us.halo", "{:.3f}"),
    ("migration", "us.migration", "{:.3f}"),
    ("statistics", "us.stats", "{:.3f}"),
    ("output", "us.output", "{:.3f}"),
    ("CG iterations", "cg_mean_iterations", "{:.2f}"),
    ("wall per step [ms]", "ms_per_step", "{:.3f}"),
]


def median_figures(summaries, keys):
    """The median over several summaries of each figure in keys (io.figure)."""
    return {k: statistics.median(io.figure(s, k) for s in summaries) for k in keys}


# --- the column of the lower liquid (seed Figs. 9-10) ---------------------------------------

def column_profile(position, kind, fluid, liquid, base, axis, radius, dz, vp, ceiling=math.inf,
                   least=1):
    """The column of fluid `liquid` a bubble pulls up: its particles above height `base`
    (the scripts take 2 d_p above the initial interface) and below `ceiling`, within
    `radius` of the vertical `axis` (x, y), in horizontal slabs of thickness dz from `base`
    up. Returns None for no column, else a dict: top (the highest particle), n (particles),
    counts and deq (each slab's count and equivalent diameter [m], 2 sqrt(area / pi),
    area = count vp / dz) and cut (the index of the lowest empty slab below the top one,
    None if the column is whole). Particles above an empty slab that are fewer than `least`
    in all are strays (a broken film's particles riding on the bubble's cap), not a piece of
    the column: they are left out, and so is the gap below them. numpy arrays in."""
    import numpy as np
    m = (kind == 0) & (fluid == liquid) & (position[:, 2] > base) & (position[:, 2] < ceiling)
    m &= np.hypot(position[:, 0] - axis[0], position[:, 1] - axis[1]) < radius
    z = position[m, 2]
    if len(z) == 0:
        return None
    nb = int(math.ceil((z.max() - base) / dz))
    slab = np.minimum(((z - base) / dz).astype(int), nb - 1)
    counts = np.bincount(slab, minlength=nb)
    while True:
        gaps = [b for b in range(nb - 1) if counts[b] == 0]
        if not gaps or counts[gaps[-1] + 1:].sum() >= least:
            break
        nb = gaps[-1]
        while nb > 0 and counts[nb - 1] == 0:
            nb -= 1
        counts = counts[:nb]
        z = z[slab < nb]
        slab = slab[slab < nb]
        if nb == 0:
            return None
    return {"top": float(z.max()), "n": int(len(z)), "counts": counts,
            "deq": 2.0 * np.sqrt(counts * vp / dz / math.pi), "cut": gaps[0] if gaps else None}
