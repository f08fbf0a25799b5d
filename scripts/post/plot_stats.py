"""Time series of stats.csv columns, one subplot each.

usage: scripts/.venv/bin/python scripts/post/plot_stats.py OUT_DIR --png FILE
           [--columns max_speed,kinetic_energy,cg_iterations]
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, plots  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--png", required=True, type=Path)
    ap.add_argument("--columns", default="max_speed,kinetic_energy,cg_iterations")
    args = ap.parse_args()

    stats = io.stats(args.out_dir)
    columns = [c.strip() for c in args.columns.split(",") if c.strip()]
    unknown = [c for c in columns if c not in stats]
    if unknown:
        ap.error(f"unknown column(s) {', '.join(unknown)}; stats.csv has {', '.join(stats)}")

    plt = plots.pyplot()
    fig, axes = plt.subplots(len(columns), 1, sharex=True, squeeze=False,
                             figsize=(7, 1.0 + 2.0 * len(columns)))
    for ax, col in zip(axes[:, 0], columns):
        ax.plot(stats["time"], stats[col], lw=1)
        ax.set_ylabel(col)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].set_title(str(args.out_dir))
    fig.tight_layout()
    plots.save(fig, args.png, dpi=150)


if __name__ == "__main__":
    main()
