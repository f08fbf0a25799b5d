#!/usr/bin/env python3
"""Runs the scaling series for scripts/perf/scaling and writes CSV and a PNG plot.

Each run is `mpirun -np R mpsflow run CASE --threads T` (strong and hybrid: the 3D dam
break; weak: a 3D hydrostatic column 0.2 m tall per rank) for a fixed
number of steps with no intermediate snapshots; the figures come from its summary.toml.
Wall time per step excludes start-up (scene generation) but includes output of the first
and last snapshots.
"""
import argparse
import csv
import os
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, plots  # noqa: E402

CASE = "cases/dam_break_3d.toml"
WEAK_CASE = "cases/hydrostatic_3d.toml"


def run(out, ranks, threads, dp, steps, case=CASE, sets=()):
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    cmd = []
    if ranks > 1:
        cmd = ["mpirun", "--oversubscribe", "--bind-to", "none", "-np", str(ranks)]
    cmd += [io.binary(), "run", case, "--out", out, "--force", "--quiet",
            "--threads", str(threads), "--set", f"particles.spacing={dp}",
            "--set", f"time.max_steps={steps}", "--set", "time.end=100",
            "--set", "output.interval=0"]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
    return io.summary(out)


def weak_sets(ranks):
    """The 3D hydrostatic column, 0.2 m of water per rank: the same slab on every rank."""
    h = 0.2 * ranks
    return (f"domain.hi=[0.1, 0.1, {h + 0.05}]", f"region.0.hi=[0.1, 0.1, {h}]")


def point(args, series, ranks, threads, dp):
    cores = os.cpu_count() or 1
    rows = []
    for r in range(args.repeats):
        out = os.path.join(args.out, f"{series}_r{ranks}_t{threads}_{r}")
        if series == "weak":
            s = run(out, ranks, threads, dp, args.steps, WEAK_CASE,
                    list(weak_sets(ranks)) + args.set)
        else:
            s = run(out, ranks, threads, dp, args.steps, sets=args.set)
        step_s = s["us_per_particle_step"]["total"] * 1e-6 * s["particles"]
        pr = s.get("per_rank", [])
        rows.append({
            "wall_per_step": step_s,
            "particles": s["particles"],
            "cg": s["cg_mean_iterations"],
            "wall_per_iteration": step_s / max(s["cg_mean_iterations"], 1.0),
            "halo": max((p["halo_seconds"] for p in pr), default=0.0) / max(s["steps"], 1),
            "migration": max((p["migration_seconds"] for p in pr), default=0.0) / max(s["steps"], 1),
            "reduction": max((p["reduction_seconds"] for p in pr), default=0.0) / max(s["steps"], 1),
            "bytes": max((p["bytes_sent_per_step"] for p in pr), default=0.0),
            "ghosts": max((p["ghosts_mean"] for p in pr), default=0.0),
            "imbalance": max((p["load_ratio"] for p in pr), default=1.0),
        })
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
    med.update(series=series, ranks=ranks, threads=threads, dp=dp,
               oversubscribed=int(ranks * threads > cores))
    print(f"{series:>6} ranks {ranks} x threads {threads}: {med['particles']} particles, "
          f"{med['wall_per_step']*1e3:.1f} ms/step (median of {args.repeats}), "
          f"CG {med['cg']:.0f} it, halo {med['halo']*1e3:.2f} ms, reductions "
          f"{med['reduction']*1e3:.2f} ms, {med['bytes']/1e3:.0f} kB sent/step"
          + ("  [oversubscribed]" if med["oversubscribed"] else ""), flush=True)
    return med


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--dp", type=float, default=0.005)
    ap.add_argument("--weak-dp", type=float, default=0.0091)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="out/scaling")
    ap.add_argument("--set", action="append", default=[],
                    help="KEY=VALUE passed to every run (repeatable)")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    print(f"cores: {os.cpu_count()}, steps per run: {a.steps}, repeats: {a.repeats}")
    rows = []
    for r in a.ranks:
        rows.append(point(a, "strong", r, 1, a.dp))
    for r in a.ranks:
        rows.append(point(a, "weak", r, 1, a.weak_dp))
    # Hybrid: the same strong-scaling case as ranks x threads on all cores.
    cores = os.cpu_count() or 1
    for r in a.ranks:
        if r <= cores and cores % r == 0 and cores // r > 1:
            rows.append(point(a, "hybrid", r, cores // r, a.dp))
    t1 = {s: next((x["wall_per_step"] for x in rows if x["series"] == s and x["ranks"] == 1), None)
          for s in ("strong", "weak")}
    for x in rows:
        base = t1["weak" if x["series"] == "weak" else "strong"]
        if base is None:
            x["efficiency"] = float("nan")
        elif x["series"] == "weak":
            # The same slab per rank: efficiency T1 / T_R; the taller column needs more CG
            # iterations, so also per CG iteration.
            w1 = next(y for y in rows if y["series"] == "weak" and y["ranks"] == 1)
            x["efficiency"] = base / x["wall_per_step"]
            x["efficiency_per_iteration"] = w1["wall_per_iteration"] / x["wall_per_iteration"]
        else:
            x["efficiency"] = base / (x["ranks"] * x["threads"] * x["wall_per_step"])
    keys = ["series", "ranks", "threads", "oversubscribed", "dp", "particles", "wall_per_step",
            "efficiency", "efficiency_per_iteration", "cg", "halo", "migration", "reduction", "bytes", "ghosts", "imbalance"]
    path = os.path.join(a.out, "scaling.csv")
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for x in rows:
            w.writerow(x)
    print(f"\n{'series':>6} {'ranks':>5} {'thr':>3} {'particles':>9} {'ms/step':>8} {'eff':>5} "
          f"{'CG it':>5} {'eff/it':>6} "
          f"{'halo ms':>7} {'red. ms':>7} {'kB/step':>8} {'imbal':>5}")
    for x in rows:
        print(f"{x['series']:>6} {x['ranks']:>5} {x['threads']:>3} {x['particles']:>9} "
              f"{x['wall_per_step']*1e3:>8.1f} {x['efficiency']:>5.2f} {x['cg']:>5.0f} "
              f"{x.get('efficiency_per_iteration', float('nan')):>6.2f} {x['halo']*1e3:>7.2f} "
              f"{x['reduction']*1e3:>7.2f} {x['bytes']/1e3:>8.0f} {x['imbalance']:>5.2f}"
              + ("  oversubscribed" if x["oversubscribed"] else ""))
    print(f"wrote {path}")
    try:
        plt = plots.pyplot()
    except ImportError:
        print("matplotlib missing: no plot (scripts/setup --plots)", file=sys.stderr)
        return
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for s, m in (("strong", "o-"), ("weak", "s-"), ("hybrid", "^--")):
        xs = [x for x in rows if x["series"] == s]
        if not xs:
            continue
        ax[0].plot([x["ranks"] for x in xs], [x["wall_per_step"] * 1e3 for x in xs], m, label=s)
        ax[1].plot([x["ranks"] for x in xs], [x["efficiency"] for x in xs], m, label=s)
    for k in range(2):
        ax[k].set_xscale("log", base=2)
        ax[k].set_xlabel("MPI ranks")
        ax[k].axvline(cores, color="grey", lw=0.8, ls=":")
        ax[k].legend()
    ax[0].set_ylabel("wall time per step [ms]")
    ax[1].set_ylabel("parallel efficiency")
    ax[1].axhline(0.85, color="red", lw=0.8, ls="--")
    ax[1].set_ylim(0, 1.2)
    fig.suptitle(f"strong: 3D dam break; weak: 3D column 0.2 m per rank; one thread per rank "
                 f"(dotted: {cores} cores)", fontsize=9)
    fig.tight_layout()
    plots.save(fig, os.path.join(a.out, "scaling.png"))


if __name__ == "__main__":
    main()
