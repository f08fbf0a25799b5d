#!/usr/bin/env python3
"""Start-up memory per rank against the number of ranks (issue 29, point 2;
docs/scaling.md, "Start-up").

Starts a case on each number of ranks (one thread each) and runs STARTUP_STEPS steps (0:
start-up and the first snapshot only), and prints the range over the ranks of: the peak
resident memory at the end of start-up (summary.toml's per_rank startup_peak_bytes: VmHWM
when `Simulation::new` returns, so the scene, the slabs and the first layout) and over the
whole process (GNU time's maximum resident set of each rank's process, which adds the steps
and the output), with the start-up's seconds. With STARTUP_BASELINE set to another mpsflow
binary the same runs are made with it too, in turn, and its whole-process peak is printed
beside (a binary older than the O(N/P) start-up has no summary figure). Oversubscribed ranks
give true memory figures, not timings.

Environment: STARTUP_CASE (default cases/bubble_water_oil.toml), STARTUP_SETS (--set
pairs, space-separated; default "particles.spacing=0.0011", about 1.8e6 particles),
STARTUP_RANKS ("1 2 4"), STARTUP_STEPS (0), STARTUP_OUT (out/startup_memory),
STARTUP_BASELINE (unset).
"""

import os
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = ROOT / "target" / "release" / "mpsflow"
MIB = float(1 << 20)


def run(binary, ranks, out, case, sets):
    """STARTUP_STEPS steps on `ranks` ranks; returns (summary or None, [whole-run peak MiB per rank])."""
    peaks = out.parent / (out.name + ".peaks")
    if peaks.exists():
        peaks.unlink()
    cmd = [
        "mpirun", "--oversubscribe", "--bind-to", "none", "-np", str(ranks),
        "/usr/bin/time", "-a", "-o", str(peaks), "-f", "%M",
        str(binary), "run", case, "--out", str(out), "--force", "--threads", "1",
        "--set", f"time.max_steps={os.environ.get('STARTUP_STEPS', '0')}", "--set", "output.interval=1e9",
    ] + [a for s in sets for a in ("--set", s)]
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    if p.returncode != 0:
        sys.exit(f"startup_memory: {binary} on {ranks} ranks failed:\n{p.stdout}{p.stderr}")
    whole = sorted(int(x) / 1024.0 for x in peaks.read_text().split())
    summary = out / "summary.toml"
    s = tomllib.loads(summary.read_text()) if summary.exists() else None
    return s, whole


def main():
    case = os.environ.get("STARTUP_CASE", "cases/bubble_water_oil.toml")
    sets = os.environ.get("STARTUP_SETS", "particles.spacing=0.0011").split()
    ranks_list = [int(r) for r in os.environ.get("STARTUP_RANKS", "1 2 4").split()]
    out_root = Path(os.environ.get("STARTUP_OUT", ROOT / "out" / "startup_memory"))
    base = os.environ.get("STARTUP_BASELINE")
    out_root.mkdir(parents=True, exist_ok=True)
    steps = os.environ.get("STARTUP_STEPS", "0")
    print(f"case {case} {' '.join(sets)}; {steps} steps; memory in MiB per rank")
    head = f"{'ranks':>5} {'particles':>10} {'start-up s':>10} {'start-up peak':>22} {'whole process':>22}"
    if base:
        head += f" {'baseline whole process':>22}"
    print(head)
    rows = []
    for ranks in ranks_list:
        s, whole = run(BIN, ranks, out_root / f"new_{ranks}", case, sets)
        start = [r["startup_peak_bytes"] / MIB for r in s["per_rank"]]
        span = lambda v: f"{min(v):.0f}-{max(v):.0f}" if len(v) > 1 else f"{v[0]:.0f}"
        line = (
            f"{ranks:>5} {s['particles']:>10} {s['startup_seconds']:>10.2f} "
            f"{span(start):>22} {span(whole):>22}"
        )
        row = [ranks, s["particles"], s["startup_seconds"], max(start), max(whole)]
        if base:
            _, bwhole = run(base, ranks, out_root / f"base_{ranks}", case, sets)
            line += f" {span(bwhole):>22}"
            row.append(max(bwhole))
        print(line, flush=True)
        rows.append(row)
    with open(out_root / "startup_memory.csv", "w") as f:
        f.write("ranks,particles,startup_s,startup_peak_mib_max,whole_peak_mib_max")
        f.write(",baseline_whole_peak_mib_max\n" if base else "\n")
        for r in rows:
            f.write(",".join(f"{x:.3f}" if isinstance(x, float) else str(x) for x in r) + "\n")
    print(f"written {out_root / 'startup_memory.csv'}")


if __name__ == "__main__":
    main()
