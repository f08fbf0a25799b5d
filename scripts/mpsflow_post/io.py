"""Readers of an mpsflow run folder (src/output.rs):

    RUN/case.toml               the case as run, every default filled in
    RUN/stats.csv               one row per statistics step (step, time, dt, cg_iterations, ...)
    RUN/summary.toml            written at the end of a run that finished: wall_seconds, steps,
                                particles, cg_mean_iterations, ..., [us_per_particle_step]
                                (the per-phase timers), [[per_rank]]
    RUN/snapshots/snap_*.h5     datasets position (n x d), velocity (n x d), pressure, fluid
                                (index into the case's fluids, -1 for walls and dummies),
                                kind (0 fluid, 1 wall, 2 dummy), id; attributes time, step

Standard library only, except the snapshot readers (numpy and h5py, imported when used).
"""
import csv
import math
import os
import tomllib
from pathlib import Path

FLUID, WALL, DUMMY = 0, 1, 2
# The fields of a snapshot file.
FIELDS = ("position", "velocity", "pressure", "fluid", "kind", "id")
# Volume per particle over d_p^dim of each lattice.
LATTICE_FILL = {"square": 1.0, "hex": math.sqrt(3) / 2, "cubic": 1.0, "hcp": 1 / math.sqrt(2)}
# Height of one lattice layer over d_p.
LATTICE_LAYER = {"square": 1.0, "hex": math.sqrt(3) / 2, "cubic": 1.0, "hcp": math.sqrt(2 / 3)}

REPO = Path(__file__).resolve().parents[2]


def binary():
    """The solver: $MPSFLOW, or the release build of this checkout."""
    return os.environ.get("MPSFLOW") or str(REPO / "target" / "release" / "mpsflow")


# --- case.toml -----------------------------------------------------------------------------

def case(run):
    """The run's case (RUN/case.toml) as a dict."""
    return tomllib.loads((Path(run) / "case.toml").read_text())


def spacing(c):
    return c["particles"]["spacing"]


def support_radius(c):
    """r_e [m]: the support (in d_p, 2.1 by default) times d_p."""
    return c["particles"].get("support", 2.1) * spacing(c)


def lattice(c):
    return c["particles"].get("lattice", "hex" if c["dim"] == 2 else "hcp")


def particle_volume(c):
    """Volume (area in 2D) per particle of the case's lattice."""
    return LATTICE_FILL[lattice(c)] * spacing(c) ** c["dim"]


def layer_height(c):
    """Height of one layer of the case's lattice [m]."""
    return LATTICE_LAYER[lattice(c)] * spacing(c)


def fluid_names(c):
    return [f["name"] for f in c["fluid"]]


def fluid_index(c, name):
    """Index of the fluid NAME (the snapshots' `fluid` value of its particles)."""
    names = fluid_names(c)
    if name not in names:
        raise SystemExit(f"no fluid {name!r} in the case ({', '.join(names)})")
    return names.index(name)


def gravity(c):
    """|g| along the vertical (the last axis)."""
    return abs(c["physics"]["gravity"][-1])


# --- stats.csv -----------------------------------------------------------------------------

def stats_rows(run):
    """stats.csv as a list of dicts of strings (empty when the file has no row)."""
    with open(Path(run) / "stats.csv") as f:
        return list(csv.DictReader(f))


def stats(run):
    """stats.csv as a dict of columns of floats (standard library)."""
    rows = stats_rows(run)
    if not rows:
        return {}
    return {k: [float(r[k]) for r in rows] for k in rows[0]}


def stats_array(run):
    """stats.csv as a dict of numpy arrays (at least 1-D)."""
    import numpy as np
    return {k: np.atleast_1d(np.array(v)) for k, v in stats(run).items()}


def centroid_key(columns, gas="bubble"):
    """The stats column of the vertical centroid of GAS (bubble_centroid_y in 2D, _z in 3D)."""
    keys = [k for k in columns if k.startswith(f"{gas}_centroid_")]
    if not keys:
        raise SystemExit(f"stats.csv has no {gas}_centroid_* column")
    return keys[-1]


# --- summary.toml --------------------------------------------------------------------------

def summary(run):
    """RUN/summary.toml as a dict, or None where the run did not finish."""
    p = Path(run) / "summary.toml"
    return tomllib.loads(p.read_text()) if p.exists() else None


# The phases that loop over every particle's neighbours (besides the search itself).
KERNEL_PHASES = ["explicit", "collision", "density", "assembly", "correct"]


def figure(s, key):
    """One figure of a summary: a top-level key, "us.<phase>" for a per-phase time in us per
    particle-step (us_per_particle_step), "per_fluid" for the whole step per fluid
    particle-step, "ms_per_step" for the wall time per step, "ns_pair.search" and
    "ns_pair.kernels" for the search and the neighbour loops (KERNEL_PHASES) in ns per
    neighbour pair of the list, or "wall_per_sim_s" for the wall seconds per simulated
    second (over the whole span for summaries that predate the key)."""
    if key in ("ns_pair.search", "ns_pair.kernels"):
        us = s["us_per_particle_step"]
        t = us.get("search", math.nan) if key.endswith("search") else sum(
            us.get(k, 0.0) for k in KERNEL_PHASES)
        return 1e3 * t / max(s["neighbours_per_particle"], 1e-30)
    if key == "wall_per_sim_s":
        if "wall_per_simulated_second" in s:
            return s["wall_per_simulated_second"]
        return s["wall_seconds"] / max(s["time"], 1e-30)
    if key == "per_fluid":
        return s["us_per_particle_step"]["total"] * s["particles"] / s["fluid_particles"]
    if key == "ms_per_step":
        return 1e3 * s["wall_seconds"] / max(s["steps"], 1)
    if key.startswith("us."):
        return s["us_per_particle_step"].get(key[3:], math.nan)
    return s.get(key, math.nan)


# --- snapshots -----------------------------------------------------------------------------

def snapshot_paths(run):
    """The run's snapshot files in order."""
    return sorted(str(p) for p in (Path(run) / "snapshots").glob("snap_*.h5"))


class Snapshot:
    """One snapshot: .time, .step, .path and the fields read (numpy arrays), e.g. .position."""

    def __init__(self, path, fields=FIELDS):
        import h5py
        self.path = path
        with h5py.File(path, "r") as h:
            self.time = float(h.attrs["time"])
            self.step = int(h.attrs["step"])
            for name in fields:
                setattr(self, name, h[name][:])

    @property
    def dim(self):
        return self.position.shape[1]


def snapshot_time(path):
    import h5py
    with h5py.File(path, "r") as h:
        return float(h.attrs["time"])


def snapshot_times(run):
    """(time, path) of every snapshot of the run."""
    return [(snapshot_time(p), p) for p in snapshot_paths(run)]


def snapshots(run, fields=FIELDS, t0=-math.inf, t1=math.inf, eps=0.0):
    """The run's snapshots with t0 - eps <= time <= t1 + eps, each read when reached."""
    for p in snapshot_paths(run):
        t = snapshot_time(p)
        if t0 - eps <= t <= t1 + eps:
            yield Snapshot(p, fields)


def first_snapshot(run, fields=FIELDS):
    paths = snapshot_paths(run)
    if not paths:
        raise SystemExit(f"no snapshot in {run}/snapshots")
    return Snapshot(paths[0], fields)


def last_snapshot(run, fields=FIELDS):
    paths = snapshot_paths(run)
    if not paths:
        raise SystemExit(f"no snapshot in {run}/snapshots")
    return Snapshot(paths[-1], fields)


def nearest_snapshot(run, t, fields=FIELDS):
    """The snapshot whose time is nearest t."""
    _, p = min(snapshot_times(run), key=lambda tp: abs(tp[0] - t))
    return Snapshot(p, fields)
