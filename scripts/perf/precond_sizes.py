#!/usr/bin/env python3
"""The preconditioners of the pressure CG against the size of the system (issue 29, point 4;
docs/performance.md, "Preconditioners and size").

For each case (a 3D tank at rest with a free surface, `hydrostatic_3d`, and the seed's
water/oil case, a closed pure-Neumann tank, `bubble_water_oil`), each target size (particles,
by the spacing that gives it: N ~ d_p^-3, then counted by `mpsflow check`), each number of
ranks and each preconditioner, runs PRECOND_STEPS steps from rest (one thread per rank) and
prints, from summary.toml: the mean and largest CG iterations, the time per step (the sum of
the phases, start-up left out), the
CG phase per step, the preconditioner's set-up share of the CG phase and the hierarchies
built. A run that stops is reported with its error. Writes the table as CSV too.

Environment: PRECOND_SIZES (default "1e5 5e5 2e6"), PRECOND_CASES ("tank seed"),
PRECOND_LIST ("jacobi two_level_additive boomeramg"), PRECOND_RANKS ("1 2"),
PRECOND_STEPS (5), PRECOND_OUT (out/precond_sizes), PRECOND_SETS (extra --set pairs,
space-separated, for every run), PRECOND_NO_BUILD=1 (use target/release/mpsflow as it is).
"""

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = ROOT / "target" / "release" / "mpsflow"
CASES = {
    "tank": ("cases/hydrostatic_3d.toml", []),
    "seed": ("cases/bubble_water_oil.toml", []),
}
MPIRUN = [
    "mpirun",
    "--oversubscribe",
    "--bind-to",
    "none",
]


def env_list(name, default):
    return os.environ.get(name, default).split()


def count(case, sets):
    """Total particles of `case` with `sets`, from `mpsflow check`."""
    args = [str(BIN), "check", case] + [a for s in sets for a in ("--set", s)]
    out = subprocess.run(args, capture_output=True, text=True, cwd=ROOT)
    m = re.search(r"^\s*total\s+(\d+)", out.stdout, re.M)
    if not m:
        sys.exit(f"precond_sizes: check failed for {case}: {out.stdout}{out.stderr}")
    return int(m.group(1))


def spacing_for(case, target, base_sets):
    """The spacing whose particle count is nearest `target` (two secant steps on N ~ d^-3)."""
    text = (ROOT / case).read_text()
    d = float(re.search(r"^\s*spacing\s*=\s*([0-9.eE+-]+)", text, re.M).group(1))
    n = count(case, base_sets + [f"particles.spacing={d}"])
    for _ in range(2):
        d = d * (n / target) ** (1.0 / 3.0)
        n = count(case, base_sets + [f"particles.spacing={d:.6g}"])
    return float(f"{d:.6g}"), n


def run(case, sets, ranks, out):
    args = [str(BIN), "run", case, "--out", str(out), "--force", "--quiet", "--threads", "1"]
    args += [a for s in sets for a in ("--set", s)]
    if ranks > 1:
        args = MPIRUN + ["-np", str(ranks)] + args
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    p = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, env=env)
    if p.returncode != 0:
        err = [l for l in (p.stdout + p.stderr).splitlines() if "rror" in l]
        return None, (err[-1] if err else f"exit {p.returncode}")
    return tomllib.loads((out / "summary.toml").read_text()), None


def main():
    if os.environ.get("PRECOND_NO_BUILD") != "1":
        subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    sizes = [float(s) for s in env_list("PRECOND_SIZES", "1e5 5e5 2e6")]
    cases = env_list("PRECOND_CASES", "tank seed")
    pcs = env_list("PRECOND_LIST", "jacobi two_level_additive boomeramg")
    ranks = [int(r) for r in env_list("PRECOND_RANKS", "1 2")]
    steps = int(os.environ.get("PRECOND_STEPS", "5"))
    extra = env_list("PRECOND_SETS", "")
    outdir = ROOT / os.environ.get("PRECOND_OUT", "out/precond_sizes")
    outdir.mkdir(parents=True, exist_ok=True)
    base = [f"time.max_steps={steps}", "time.end=100", "output.interval=0"] + extra
    head = (
        "| case | particles | ranks | preconditioner | CG it. mean | max | s per step "
        "| CG s per step | set-up share | hierarchies |"
    )
    print(head)
    print("|" + "---|" * 10)
    rows = []
    for c in cases:
        case, case_sets = CASES[c]
        for target in sizes:
            d, n = spacing_for(case, target, case_sets)
            for r in ranks:
                for pc in pcs:
                    sets = base + case_sets + [
                        f"particles.spacing={d}",
                        f'pressure.preconditioner="{pc}"',
                    ]
                    out = outdir / f"{c}_{n}_{r}r_{pc}"
                    s, err = run(case, sets, r, out)
                    if s is None:
                        line = f"| {c} | {n} | {r} | {pc} | stopped: {err} |||||"
                        rows.append([c, n, r, pc, "", "", "", "", "", "", err])
                    else:
                        us = s["us_per_particle_step"]
                        cg_s = us["cg"] * 1e-6 * s["particles"]
                        tot_s = us["total"] * 1e-6 * s["particles"]
                        row = [
                            c,
                            n,
                            r,
                            pc,
                            f"{s['cg_mean_iterations']:.1f}",
                            f"{s['cg_max_iterations']}",
                            f"{tot_s:.3f}",
                            f"{cg_s:.3f}",
                            f"{100 * s.get('cg_setup_share', 0.0):.1f}%",
                            f"{s.get('cg_setups', 0)}",
                            "",
                        ]
                        rows.append(row)
                        line = "| " + " | ".join(str(v) for v in row[:10]) + " |"
                    print(line, flush=True)
    with open(outdir / "table.csv", "w") as f:
        f.write(
            "case,particles,ranks,preconditioner,cg_mean,cg_max,s_per_step,"
            "cg_s_per_step,setup_share,hierarchies,error\n"
        )
        for row in rows:
            f.write(",".join(str(v) for v in row) + "\n")
    print(f"precond_sizes: table in {outdir / 'table.csv'}")


if __name__ == "__main__":
    main()
