#!/usr/bin/env python3
"""Measured memory per particle of a run against `check`'s estimate (docs/scaling.md,
"Memory per particle"; src/sim/report.rs `bytes_per_particle`).

For each case and preconditioner, runs MEM_STEPS steps (one thread, one rank, no snapshot
after the first) at two spacings and takes the slope of the process's peak resident memory
(GNU time's maximum resident set) over the particle count: bytes per particle without the
process's fixed size. Prints it beside the estimate that `check` prints ("memory
estimate: ... bytes per particle") and their ratio. A last column gives the first
snapshot's cost: the slope of the peak of a run of 0 steps (start-up and the snapshot at
t = 0) less that of the start-up alone (summary.toml's startup_peak_bytes).

Environment: MEM_CASES (default "dam_break_3d bubble_water_oil dam_break_2d"),
MEM_PRECONDS ("two_level_additive boomeramg"; "default" sets none, the case's own), MEM_STEPS
(2), MEM_OUT (out/memory). The spacings are each case's own times MEM_SCALES ("0.55 0.7"; 2D
cases "0.3 0.4"), or MEM_SPACINGS ("0.004 0.003": these, in metres). To measure another build
the same way (issue 27's "kept or lowered"): MEM_BIN (its binary) and MEM_CASE_ROOT (the
directory whose cases/ it reads, e.g. a worktree of that commit); this build reads the same
case files with MEM_CASE_ROOT alone. A build whose summary lacks startup_peak_bytes gets no
snapshot column.
"""

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("MEM_BIN", ROOT / "target" / "release" / "mpsflow"))
CASES = Path(os.environ.get("MEM_CASE_ROOT", ROOT)) / "cases"


def spacing(case):
    text = (CASES / f"{case}.toml").read_text()
    return float(re.search(r"^\s*spacing\s*=\s*([0-9.eE+-]+)", text, re.M).group(1))


def run(case, sets, steps, out):
    peak = out.parent / (out.name + ".peak")
    cmd = ["/usr/bin/time", "-o", str(peak), "-f", "%M", str(BIN), "run",
           str(CASES / f"{case}.toml"), "--out", str(out), "--force", "--threads", "1",
           "--set", f"time.max_steps={steps}", "--set", "output.interval=1e9"]
    cmd += [a for s in sets for a in ("--set", s)]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        sys.exit(f"memory_per_particle: {case} {sets} failed:\n{p.stdout[-2000:]}{p.stderr[-2000:]}")
    s = tomllib.loads((out / "summary.toml").read_text())
    est = re.search(r"memory estimate: [0-9.]+ MiB \(([0-9]+) bytes per particle\)", p.stdout)
    return (s["particles"], int(peak.read_text().split()[0]) * 1024.0,
            s.get("startup_peak_bytes", float("nan")), float(est.group(1)) if est else float("nan"))


def main():
    cases = os.environ.get("MEM_CASES", "dam_break_3d bubble_water_oil dam_break_2d").split()
    preconds = os.environ.get("MEM_PRECONDS", "two_level_additive boomeramg").split()
    steps = int(os.environ.get("MEM_STEPS", "2"))
    out = Path(os.environ.get("MEM_OUT", ROOT / "out" / "memory"))
    out.mkdir(parents=True, exist_ok=True)
    print(f"{'case':<18} {'preconditioner':<20} {'particles':>17} {'measured B/p':>12} "
          f"{'estimate B/p':>12} {'ratio':>6} {'snapshot B/p':>12}")
    for case in cases:
        d = spacing(case)
        scales = os.environ.get("MEM_SCALES", "0.55 0.7").split()
        if case.endswith("_2d"):
            scales = ["0.3", "0.4"]
        spacings = [d * float(sc) for sc in scales]
        if "MEM_SPACINGS" in os.environ:
            spacings = [float(x) for x in os.environ["MEM_SPACINGS"].split()]
        for pc in preconds:
            rows = []
            for sp in spacings:
                sc = f"{sp:.6g}"
                sets = [f"particles.spacing={sp:.6g}"]
                if pc != "default":
                    sets.append(f'pressure.preconditioner="{pc}"')
                n, rss, _, est = run(case, sets, steps, out / f"{case}_{pc}_{sc}")
                n0, rss0, start0, _ = run(case, sets, 0, out / f"{case}_{pc}_{sc}_0")
                rows.append((n, rss, est, rss0 - start0))
            (n1, m1, e1, s1), (n2, m2, e2, s2) = rows
            slope = (m1 - m2) / (n1 - n2)
            snap = (s1 - s2) / (n1 - n2)
            print(f"{case:<18} {pc:<20} {n2:>8}-{n1:<8} {slope:>12.0f} {e1:>12.0f} "
                  f"{slope / e1:>6.2f} {snap:>12.0f}", flush=True)


if __name__ == "__main__":
    main()
