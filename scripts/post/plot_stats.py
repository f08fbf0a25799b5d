"""Time series of stats.csv columns, one subplot each.

usage: scripts/.venv/bin/python scripts/post/plot_stats.py OUT_DIR --png FILE
           [--columns max_speed,kinetic_energy,cg_iterations]
"""
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--png", required=True, type=Path)
    ap.add_argument("--columns", default="max_speed,kinetic_energy,cg_iterations")
    args = ap.parse_args()

    stats = np.genfromtxt(args.out_dir / "stats.csv", delimiter=",", names=True)
    columns = [c.strip() for c in args.columns.split(",") if c.strip()]
    unknown = [c for c in columns if c not in stats.dtype.names]
    if unknown:
        ap.error(f"unknown column(s) {', '.join(unknown)}; stats.csv has {', '.join(stats.dtype.names)}")

    fig, axes = plt.subplots(len(columns), 1, sharex=True, squeeze=False,
                             figsize=(7, 1.0 + 2.0 * len(columns)))
    for ax, col in zip(axes[:, 0], columns):
        ax.plot(stats["time"], stats[col], lw=1)
        ax.set_ylabel(col)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].set_title(str(args.out_dir))
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=150)
    print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
