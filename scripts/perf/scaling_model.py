#!/usr/bin/env python3
"""Communication-volume model of the z-slab decomposition (docs/scaling.md).

Extrapolates, from the byte counts of mpsflow's halo exchange and the reductions of its
time step, the halo bytes per step per rank, the reductions per step, the ghost fraction
and the memory per rank, for a 3D HCP block of N particles on P ranks. Optionally
calibrates the bytes per ghost against a measured scaling.csv (scripts/perf/scaling).

  python3 scripts/perf/scaling_model.py [--csv out/scaling/scaling.csv]
"""
import argparse
import csv
import math

# Words of one particle record in a halo build or migration (pos, vel: D each; pressure,
# fluid, kind, id, partner), 8 bytes each, D = 3.
RECORD_BYTES = (2 * 3 + 5) * 8
# Forward refreshes per step per ghost: pos+vel twice (start of step, after collision),
# surface flag, pressure twice; the CG search direction once per iteration.
REFRESH_BYTES = 2 * 48 + 1 + 2 * 8
CG_BYTES = 8
# Reductions per CG iteration (max and exact-sum pair, twice) and per step outside CG
# (dt, domain-check agreement, migration count, two statistics, CG start pair).
RED_PER_ITER = 4
RED_PER_STEP = 8
# Peak memory per particle, owned or ghost: the seed case with BoomerAMG (the choice of
# `auto` at this size), measured by scripts/perf/memory_per_particle.py (docs/scaling.md,
# "Memory per particle"); a snapshot's transient is within it.
BYTES_PER_PARTICLE = 2325
# HCP: volume per particle d_p^3 / sqrt(2); halo depth r_e = 2.1 d_p.
SUPPORT = 2.1
DENSITY = math.sqrt(2.0)  # particles per d_p^3


def model(n, p, aspect=1.0, cg_iter=60, lat_us=2.0, bw_gbs=10.0, us_per_ps=2.0):
    """N particles in a box of height = aspect x width, on P slabs."""
    # Width w and height h in units of d_p with w^2 h DENSITY = N.
    w = (n / (DENSITY * aspect)) ** (1.0 / 3.0)
    h = aspect * w
    thick = h / p
    per_face = DENSITY * w * w * SUPPORT  # ghosts received through one face
    faces = 2 if p > 1 else 0
    ghosts = faces * per_face
    owned = n / p
    bytes_step = ghosts * (RECORD_BYTES + REFRESH_BYTES + CG_BYTES * cg_iter)
    reductions = RED_PER_STEP + RED_PER_ITER * cg_iter
    t_comp = owned * us_per_ps * 1e-6
    t_halo = bytes_step / (bw_gbs * 1e9)
    t_red = reductions * lat_us * 1e-6 * math.log2(max(p, 2))
    return {
        "N": n, "P": p, "slab_dp": thick, "ok": thick >= SUPPORT,
        "owned": owned, "ghosts": ghosts, "ghost_frac": ghosts / owned,
        "halo_MB": bytes_step / 1e6, "reductions": reductions,
        "mem_GB": (owned + ghosts) * BYTES_PER_PARTICLE / 1e9,
        "t_comp": t_comp, "t_halo": t_halo, "t_red": t_red,
        "eff": t_comp / (t_comp + t_halo + t_red + ghosts * 0.5 * us_per_ps * 1e-6),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--csv", help="measured scaling.csv to compare bytes per step with")
    a = ap.parse_args()
    print("assumptions: HCP, r_e = 2.1 d_p, 60 CG iterations per step, 2 us per particle-step,")
    print("  allreduce latency 2 us x log2(P), 10 GB/s per rank link; a ghost costs half an owned")
    print("  particle (search and density only)")
    print(f"bytes per ghost per step: {RECORD_BYTES} (build) + {REFRESH_BYTES} (refreshes) + "
          f"{CG_BYTES} x CG iterations")
    print()
    hdr = (f"{'N':>8} {'P':>5} {'aspect':>6} {'slab/d_p':>8} {'owned':>9} {'ghost%':>7} "
           f"{'halo MB':>8} {'red/step':>8} {'mem GB':>7} {'t_comp s':>8} {'t_halo s':>8} "
           f"{'t_red s':>8} {'eff':>5}")
    print(hdr)
    for n, aspect in ((1e9, 1.0), (1e9, 2.0)):
        for p in (1, 10, 100, 250, 500, 1000):
            m = model(n, p, aspect)
            flag = "" if m["ok"] else "  slab < r_e: not possible"
            print(f"{n:>8.0e} {p:>5} {aspect:>6.1f} {m['slab_dp']:>8.1f} {m['owned']:>9.2e} "
                  f"{100*m['ghost_frac']:>6.1f}% {m['halo_MB']:>8.0f} {m['reductions']:>8} "
                  f"{m['mem_GB']:>7.1f} {m['t_comp']:>8.2f} {m['t_halo']:>8.3f} "
                  f"{m['t_red']:>8.4f} {m['eff']:>5.2f}{flag}")
    for n, aspect in ((1e9, 1.0), (1e9, 2.0)):
        w = (n / (DENSITY * aspect)) ** (1.0 / 3.0)
        pmax = int(aspect * w / SUPPORT)
        p_half = int(aspect * w / (4 * SUPPORT))
        print(f"N = {n:.0e}, height/width {aspect}: at most {pmax} slabs (slab >= r_e); ghosts "
              f"equal half the owned particles at P = {p_half}")
    if a.csv:
        print()
        print("measured (scripts/perf/scaling) against the model's bytes per ghost:")
        with open(a.csv) as f:
            for row in csv.DictReader(f):
                if int(row["ranks"]) < 2:
                    continue
                g = float(row["ghosts"])
                cg = float(row["cg"])
                pred = g * (RECORD_BYTES + REFRESH_BYTES + CG_BYTES * cg)
                print(f"  {row['series']:>6} P={row['ranks']:>2}: ghosts {g:.0f}, CG {cg:.0f} it, "
                      f"bytes/step measured {float(row['bytes']):.3e}, model {pred:.3e}")


if __name__ == "__main__":
    main()
