"""Benchmark table for scripts/perf/bench: medians over the run*/summary.toml of each directory.

usage: python3 scripts/perf/bench_table.py [--csv FILE] DIR [DIR ...]
Standard library only, so the benchmark needs no virtual environment.
"""
import csv
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402

# (column heading, figure of mpsflow_post.io.figure, format)
COLUMNS = [
    ("particles", "particles", "{:.0f}"),
    ("fluid", "fluid_particles", "{:.0f}"),
    ("steps", "steps", "{:.0f}"),
    ("cg_iter", "cg_mean_iterations", "{:.1f}"),
    ("total", "us.total", "{:.3f}"),
    ("per_fluid", "per_fluid", "{:.3f}"),
    ("non_press", "us.non_pressure", "{:.3f}"),
    ("search", "us.search", "{:.3f}"),
    ("explicit", "us.explicit", "{:.3f}"),
    ("density", "us.density", "{:.3f}"),
    ("assembly", "us.assembly", "{:.3f}"),
    ("cg", "us.cg", "{:.3f}"),
    ("correct", "us.correct", "{:.3f}"),
    ("GB/s", "cg_matvec_gbytes_per_s", "{:.1f}"),
]


def row(bench_dir):
    """Case, d_p, threads (from the directory name <case>_<dp>_<threads>t) and medians."""
    name, dp, threads = bench_dir.name.rsplit("_", 2)
    runs = sorted(bench_dir.glob("run*/summary.toml"))
    if not runs:
        sys.exit(f"bench_table: no run*/summary.toml in {bench_dir}")
    summaries = [io.summary(p.parent) for p in runs]
    medians = [statistics.median(io.figure(s, key) for s in summaries) for _, key, _ in COLUMNS]
    return [name, dp, threads.rstrip("t")] + medians


def main(argv):
    csv_path = None
    if argv[:1] == ["--csv"]:
        csv_path, argv = argv[1], argv[2:]
    if not argv:
        sys.exit(__doc__)
    rows = [row(Path(d)) for d in argv]
    head = ["case", "d_p", "threads"] + [c[0] for c in COLUMNS]
    text = [[r[0], r[1], r[2]] + [f.format(v) for (_, _, f), v in zip(COLUMNS, r[3:])] for r in rows]
    widths = [max(len(x) for x in col) for col in zip(head, *text)]
    print("medians; times in us per particle-step (all particles: fluid, wall, dummy);")
    print("per_fluid: the whole step per fluid particle-step")
    for line in [head] + text:
        print("  ".join(x.rjust(w) if i > 0 else x.ljust(w) for i, (x, w) in enumerate(zip(line, widths))))
    if csv_path:
        Path(csv_path).parent.mkdir(parents=True, exist_ok=True)
        with open(csv_path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["case", "d_p", "threads"] + [c[1].replace("us.", "us_") for c in COLUMNS])
            w.writerows(rows)
        print(f"wrote {csv_path}")


if __name__ == "__main__":
    main(sys.argv[1:])
