"""The runs of scripts/studies/stability as time series (docs/stability.png): the largest fluid speed
against time, one panel per group of runs; a run that was stopped ends with a cross.

usage: scripts/.venv/bin/python scripts/studies/stability_plot.py [OUT_DIR] --png FILE
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, plots  # noqa: E402

plt = plots.pyplot()

GROUPS = [
    ("density, viscosity, tension ratios", ["base", "rho1000", "rho20000", "visc1e4", "cap3"]),
    ("time step beyond its limits", ["cap6", "cap12", "nocap", "cfl02", "cfl05", "cfl1"]),
    ("resolution; dam break in air particles", ["coarse", "fine", "air_db", "air_db_ho"]),
]


def main():
    args = [a for a in sys.argv[1:]]
    png = args[args.index("--png") + 1]
    del args[args.index("--png"):args.index("--png") + 2]
    out = Path(args[0]) if args else Path("out/stability")
    fig, axes = plt.subplots(1, len(GROUPS), figsize=(15, 4.2))
    for ax, (title, names) in zip(axes, GROUPS):
        for name in names:
            if not (out / name / "stats.csv").exists():
                continue
            s = io.stats(out / name)
            if not s:
                continue
            t = s["time"]
            v = [max(x, 1e-4) for x in s["max_speed"]]
            (line,) = ax.plot(t, v, lw=1, label=name)
            if io.summary(out / name) is None:
                ax.plot(t[-1], v[-1], "x", color=line.get_color(), ms=8)
        ax.set_yscale("log")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("largest fluid speed [m/s]")
        ax.set_title(title + " (x: stopped)", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    plots.save(fig, png, dpi=100)


if __name__ == "__main__":
    main()
