"""Benchmark table for scripts/perf/bench: medians over the run*/summary.toml of each directory.

usage: python3 scripts/perf/bench_table.py [--csv FILE] [--stream T=GBS,...] DIR [DIR ...]

Each DIR is named <case>_<d_p>_<threads>t or <case>_<d_p>_<threads>t<ranks>r. --stream gives
the STREAM triad bandwidth per thread count (e.g. 1=14.1,2=21.6), for the matrix-vector
product's share of it. On R ranks the GB/s column is rank 0's; the share counts R times it
against the STREAM of R x threads.
Standard library only, so the benchmark needs no virtual environment.
"""
import csv
import re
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
    ("nb", "neighbours_per_particle", "{:.1f}"),
    ("wall_pairs", "wall_pair_share", "{:.2f}"),
    ("fluid_wall_pairs", "fluid_wall_pair_share", "{:.2f}"),
    ("ns/pair_search", "ns_pair.search", "{:.1f}"),
    ("ns/pair_kernels", "ns_pair.kernels", "{:.1f}"),
    ("GB/s", "cg_matvec_gbytes_per_s", "{:.1f}"),
    ("B/particle", "bytes_per_particle", "{:.0f}"),
    ("wall_s/sim_s", "wall_per_sim_s", "{:.0f}"),
]


def label(bench_dir):
    """Case, d_p, threads and ranks from the directory name."""
    m = re.fullmatch(r"(.+)_([^_]+)_(\d+)t(?:(\d+)r)?", bench_dir.name)
    if not m:
        sys.exit(f"bench_table: {bench_dir.name} is not <case>_<d_p>_<T>t[<R>r]")
    return m.group(1), m.group(2), int(m.group(3)), int(m.group(4) or 1)


def row(bench_dir):
    """Case, d_p, threads, ranks and the medians of the COLUMNS."""
    name, dp, threads, ranks = label(bench_dir)
    runs = sorted(bench_dir.glob("run*/summary.toml"))
    if not runs:
        sys.exit(f"bench_table: no run*/summary.toml in {bench_dir}")
    summaries = [io.summary(p.parent) for p in runs]
    medians = [statistics.median(io.figure(s, key) for s in summaries) for _, key, _ in COLUMNS]
    return [name, dp, threads, ranks] + medians


def main(argv):
    csv_path, stream = None, {}
    while argv[:1] in (["--csv"], ["--stream"]):
        if argv[0] == "--csv":
            csv_path = argv[1]
        else:
            stream = {int(k): float(v) for k, v in (kv.split("=") for kv in argv[1].split(","))}
        argv = argv[2:]
    if not argv:
        sys.exit(__doc__)
    rows = [row(Path(d)) for d in argv]
    gbs = [c[0] for c in COLUMNS].index("GB/s") + 4
    share = []
    for r in rows:
        s = stream.get(r[2] * r[3])
        share.append(100.0 * r[3] * r[gbs] / s if s else float("nan"))
    head = ["case", "d_p", "threads", "ranks"] + [c[0] for c in COLUMNS] + ["%STREAM"]
    text = [[r[0], r[1], str(r[2]), str(r[3])]
            + [f.format(v) for (_, _, f), v in zip(COLUMNS, r[4:])] + [f"{p:.0f}"]
            for r, p in zip(rows, share)]
    widths = [max(len(x) for x in col) for col in zip(head, *text)]
    print("medians; times in us per particle-step (all particles: fluid, wall, dummy);")
    print("per_fluid: the whole step per fluid particle-step; nb: neighbours per particle;")
    print("ns/pair: the search, and the neighbour loops (explicit, collision, density,")
    print("assembly, correct), per neighbour pair; GB/s: the CG's matrix-vector product")
    print("(rank 0's on several ranks; %STREAM counts every rank's);")
    print("wall_s/sim_s: wall seconds per simulated second")
    if stream:
        print("STREAM triad [GB/s]: " + ", ".join(f"{k} thread(s) {v:.1f}" for k, v in sorted(stream.items())))
    for line in [head] + text:
        print("  ".join(x.rjust(w) if i > 0 else x.ljust(w) for i, (x, w) in enumerate(zip(line, widths))))
    if csv_path:
        Path(csv_path).parent.mkdir(parents=True, exist_ok=True)
        with open(csv_path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["case", "d_p", "threads", "ranks"]
                       + [c[1].replace("us.", "us_").replace("ns_pair.", "ns_pair_") for c in COLUMNS]
                       + ["stream_share_percent"])
            w.writerows(r + [p] for r, p in zip(rows, share))
        print(f"wrote {csv_path}")


if __name__ == "__main__":
    main(sys.argv[1:])
